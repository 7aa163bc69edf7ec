from setuptools import find_packages, setup

package_name = 'wmr_kanayama'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', ['config/supervisor_kanayama.yaml']),
        # its scheme, named 'kanayama' wherever a scheme is named (wmr_supervisor.schemes)
        ('share/ament_index/resource_index/wmr_schemes', ['resource/wmr_schemes/' + package_name]),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='WMR hybrid-control maintainers',
    maintainer_email='maintainers@wmr-hybrid-control.org',
    description="Kanayama's kinematic tracking controller (ICRA 1990) as a controller kind of wmr_controllers, on an inner (v, omega) loop.",
    license='Apache-2.0',
    entry_points={
        # The one place the workspace learns of this kind (wmr_controllers.registry).
        'wmr_controllers.kinds': ['kanayama = wmr_kanayama.kanayama:KanayamaController'],
    },
)
