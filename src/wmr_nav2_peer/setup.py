from setuptools import find_packages, setup

package_name = 'wmr_nav2_peer'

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
    description="The Nav2 peer: Nav2's Rotation Shim around Regulated Pure Pursuit, a controller kind on an inner (v, omega) loop.",
    license='Apache-2.0',
    entry_points={
        'wmr_controllers.kinds': ['nav2_peer = wmr_nav2_peer.nav2_peer:Nav2PeerController'],
    },
)
