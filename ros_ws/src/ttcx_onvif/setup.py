from glob import glob

from setuptools import setup

package_name = 'ttcx_onvif'

setup(
    name=package_name,
    version='0.1.0',
    packages=[package_name],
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
    description=('TTC-X ONVIF adapter: real PTZ cameras behind the set-tilt service (presets per '
                 'orientation, capability check, move timeout, dwell, down detection).'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'onvif_adapter = ttcx_onvif.onvif_node:main',
        ],
    },
)
