from setuptools import find_packages, setup

package_name = 'wmr_robustness'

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
    description='Robustness studies: perturbed runs sampled from a study file, a compiled batch '
                'runner, and the Monte Carlo driver on dask.distributed.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'monte_carlo = wmr_robustness.monte_carlo:main',
            'tune = wmr_robustness.tune:main',
        ],
    },
)
