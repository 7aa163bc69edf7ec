from setuptools import find_packages, setup

package_name = 'wmr_scenario'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='WMR hybrid-control maintainers',
    maintainer_email='maintainers@wmr-hybrid-control.org',
    description="The composition root: a run's configuration from the parameter files, the "
                'perturbed plant, and the offline runner (the graph in one loop, without ROS).',
    license='Apache-2.0',
)
