from glob import glob
import os

from setuptools import setup

package_name = 'ttcx_sim_bridge'


def tree(folder):
    """data_files entries installing folder/** under share/<package>/folder."""
    out = {}
    for path in glob(os.path.join(folder, '**', '*'), recursive=True):
        if os.path.isfile(path):
            dest = os.path.join('share', package_name, os.path.dirname(path))
            out.setdefault(dest, []).append(path)
    return sorted(out.items())


setup(
    name=package_name,
    version='0.1.0',
    packages=[package_name],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        # ships scenarios: ttcx_core.network finds share/<package>/scenarios through this
        ('share/ament_index/resource_index/ttcx_scenarios',
         ['resource/scenarios_index/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ] + tree('scenarios'),
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='TTC-X developers',
    maintainer_email='ttcx-dev@ttcx.org',
    description=('TTC-X simulator bridge: the SUMO digital twin (scenarios, demand, simulated '
                 'cameras, rendered frames), the bridge node and the run monitor.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sumo_bridge = ttcx_sim_bridge.bridge_node:main',
            'monitor = ttcx_sim_bridge.monitor_node:main',
            'scenario_cameras = ttcx_sim_bridge.sumo_import:main',
        ],
    },
)
