from setuptools import find_packages, setup

package_name = 'wmr_analysis'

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
    description='Offline runner, bag analysis, metrics, figures, reports and the experiments.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'offline = wmr_analysis.offline:main',
            'analyze = wmr_analysis.analyze:main',
            'compare = wmr_analysis.compare:main',
        ],
    },
)
