from setuptools import find_packages, setup

package_name = 'wmr_tools'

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
    description='The tools beside a run: the scenario monitor, the live view (the graph in Foxglove) '
                'and the Foxglove layout.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'scenario_monitor = wmr_common.entry:scenario_monitor',
            'live_view = wmr_common.entry:live_view',
            'foxglove_layout = wmr_tools.foxglove_layout:main',
        ],
    },
)
