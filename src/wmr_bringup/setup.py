from setuptools import find_packages, setup

package_name = 'wmr_bringup'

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
    description='The bring-up of the graph: its nodes, their files and order, and the two layouts '
                '(every node its own process, or the control loop composed in one process).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'run = wmr_bringup.entry:run',
            'loop = wmr_bringup.entry:loop',
            'stress = wmr_bringup.stress:main',
        ],
    },
)
