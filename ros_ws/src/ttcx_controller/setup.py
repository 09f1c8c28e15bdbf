from glob import glob

from setuptools import setup

package_name = 'ttcx_controller'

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
    description=('TTC-X controllers: one per pan-tilt camera, choosing its orientation '
                 '(PiCOL and baselines).'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'controller_node = ttcx_controller.controller_node:main',
            'route_planner = ttcx_controller.route_planner_node:main',
            'experiment = ttcx_controller.experiments:main',
        ],
    },
)
