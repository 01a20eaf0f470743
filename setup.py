"""ament_python package ds_testbed (colcon-buildable; also pip-installable into a venv)."""
from glob import glob

from setuptools import setup

PACKAGE = 'ds_testbed'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=['ds_sim', 'ds_controller', 'ds_testbed', 'ds_testbed.bag', 'ds_testbed.nodes'],
    package_data={'ds_testbed': ['data/*.txt']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/config/sweeps', glob('config/sweeps/*.yaml')),
        ('share/' + PACKAGE + '/config/sros2', glob('config/sros2/*.xml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='ds_testbed developers',
    maintainer_email='ds_testbed@example.org',
    description='Dynamic substructuring with an active mass driver on ROS 2',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'ds-design = ds_testbed.design_tool:main',
            'plant_sim = ds_testbed.nodes.plant_sim_node:main',
            'hydraulic_controller = ds_testbed.nodes.hydraulic_controller_node:main',
            'ds_controller = ds_testbed.nodes.ds_controller_node:main',
            'signal_generator = ds_testbed.nodes.signal_generator_node:main',
            'recorder = ds_testbed.nodes.recorder_node:main',
            'hardware_bridge = ds_testbed.nodes.hardware_bridge_node:main',
            'daq_emulator = ds_testbed.daq_emulator:main',
            'frf_analyzer = ds_testbed.nodes.frf_analyzer_node:main',
            'ds-graph = ds_testbed.nodes.graph:main',
            'ds-run = ds_testbed.runner:main',
            'ds-report = ds_testbed.report_tool:main',
            'ds-analyze = ds_testbed.analyze:main',
            'ds-sweep = ds_testbed.sweep:main',
            'ds-reproduce = ds_testbed.reproduction:main',
            'ds-identify = ds_testbed.identify:main',
        ],
    },
)
