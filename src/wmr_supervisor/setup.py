from setuptools import find_packages, setup

package_name = 'wmr_supervisor'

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
    description='Hybrid automaton with a multiple-Lyapunov-function switching condition, and the supervisor node that activates one controller at a time.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'supervisor = wmr_common.entry:supervisor',
        ],
    },
)
