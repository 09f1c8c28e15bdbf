from glob import glob

from setuptools import setup

package_name = 'ttcx_predictor'

setup(
    name=package_name,
    version='0.1.0',
    packages=[package_name],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
        ('share/' + package_name + '/models', glob('models/*.pt')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='TTC-X developers',
    maintainer_email='ttcx-dev@ttcx.org',
    description=('TTC-X predictor: fusion of partial camera observations with a K-step '
                 'link forecast.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'predictor_node = ttcx_predictor.predictor_node:main',
        ],
    },
)
