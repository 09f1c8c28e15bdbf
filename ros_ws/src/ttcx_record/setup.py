from glob import glob

from setuptools import setup

package_name = 'ttcx_record'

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
    description=('TTC-X recording and replay: rosbag2 (MCAP) recorder, replayer with /clock, '
                 'evaluation of a recorded run.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'recorder = ttcx_record.recorder_node:main',
            'replayer = ttcx_record.replayer_node:main',
            'ttcx_bag = ttcx_record.cli:main',
        ],
    },
)
