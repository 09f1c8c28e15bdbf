from glob import glob

from setuptools import setup

package_name = 'ttcx_core'

setup(
    name=package_name,
    version='0.1.0',
    packages=[package_name, package_name + '.ros'],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='TTC-X developers',
    maintainer_email='ttcx-dev@ttcx.org',
    description=('TTC-X base: the network model, names and QoS kinds, boundary validation, '
                 'health counters, the security guard, ground-plane geometry, tilt checks and '
                 'run metrics (pure Python); its ROS side (ttcx_core.ros), the network server.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'network_node = ttcx_core.ros.network_node:main',
        ],
    },
)
