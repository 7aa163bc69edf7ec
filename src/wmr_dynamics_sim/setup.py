from setuptools import find_packages, setup

package_name = 'wmr_dynamics_sim'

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
    description='Dynamic model of the differential-drive WMR (IMECE2003-43493, eqs. 1-5) and the plant simulator node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'plant = wmr_common.entry:plant',
        ],
    },
)
