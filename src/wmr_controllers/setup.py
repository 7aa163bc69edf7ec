from setuptools import find_packages, setup

package_name = 'wmr_controllers'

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
    description='Input-output linearizing trajectory-tracking controllers (eqs. 6-11), limits and Lyapunov functions, one node per controller.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'controller = wmr_common.entry:controller',
            'position_controller = wmr_common.entry:position_controller',
            'heading_controller = wmr_common.entry:heading_controller',
        ],
        # The controller kinds of this package (wmr_controllers.registry: the group any package
        # publishes its kinds in).
        'wmr_controllers.kinds': [
            'position = wmr_controllers.controllers:PositionController',
            'heading = wmr_controllers.controllers:HeadingController',
        ],
    },
)
