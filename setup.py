"""Build script of the lowthrust_ros ament_python package (it also ships lowthrust_core)."""

from glob import glob

from setuptools import setup

PACKAGE = 'lowthrust_ros'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=['lowthrust_core', 'lowthrust_ros'],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/config/transfers', glob('config/transfers/*.yaml')),
    ],
    install_requires=['setuptools'],
    # Sweeps on a Dask cluster (docs/sweeps.md); pinned in requirements.txt.
    extras_require={'dask': ['dask>=2026.8.0', 'distributed>=2026.8.0']},
    zip_safe=True,
    maintainer='lowthrust developers',
    maintainer_email='dev@lowthrust.invalid',
    description='Optimal many-revolution low-thrust orbit transfers as a ROS 2 node.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'optimiser = lowthrust_ros.entry:optimiser',
            'request = lowthrust_ros.request_client:main',
            'main_job = lowthrust_ros.main_job:main',
        ],
    },
)
