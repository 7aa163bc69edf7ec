from setuptools import find_packages, setup

package_name = 'wmr_trajectory'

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
    description='Reference trajectories (the Fig. 5 staircases of the paper, polylines, smooth curves) and the reference generator node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'trajectory_generator = wmr_common.entry:trajectory_generator',
        ],
    },
)
