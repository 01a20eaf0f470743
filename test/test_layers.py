"""The layers run one way (issue 14): the plant and controller cores import nothing of
ds_testbed, and only ds_testbed.nodes imports rclpy. Each check imports every module of a
package in a fresh interpreter, so nothing another test loaded can hide an import."""
import pkgutil
import subprocess
import sys

import pytest

from helpers import REPO

pytestmark = pytest.mark.process          # each check imports in a fresh interpreter

CHECK = """
import importlib, pkgutil, sys
package = importlib.import_module({package!r})
for info in pkgutil.iter_modules(package.__path__, {package!r} + '.'):
    if info.name != 'ds_testbed.nodes':
        importlib.import_module(info.name)
print(' '.join(sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'ds_testbed')
                      or m.startswith('ds_testbed.nodes'))))
"""


def loaded_by(package):
    """The rclpy and ds_testbed modules loaded by importing every module of `package`."""
    out = subprocess.run([sys.executable, '-c', CHECK.format(package=package)], cwd=REPO,
                         capture_output=True, text=True, timeout=120, check=True).stdout
    return set(out.split())


@pytest.mark.parametrize('package', ['ds_sim', 'ds_controller'])
def test_the_cores_import_neither_ds_testbed_nor_rclpy(package):
    assert loaded_by(package) == set()


def test_only_the_nodes_package_imports_rclpy():
    loaded = loaded_by('ds_testbed')
    assert not {m for m in loaded if m.split('.')[0] == 'rclpy'}, loaded
    assert not {m for m in loaded if m.startswith('ds_testbed.nodes')}, loaded


def test_every_module_of_the_nodes_package_is_a_ros_module():
    """The other side: the nodes package holds the ROS modules, not ROS-free logic that
    a core could use (each of its modules imports rclpy, directly or through ros_common)."""
    import ds_testbed.nodes as nodes
    names = [info.name for info in pkgutil.iter_modules(nodes.__path__)]
    assert 'ros_common' in names and len(names) >= 9
    for name in names:
        text = (REPO / 'ds_testbed' / 'nodes' / f'{name}.py').read_text()
        assert 'rclpy' in text or 'from .ros_common import' in text, name


@pytest.mark.parametrize('module', ['ds_testbed.nodes.hydraulic_controller_node',
                                    'ds_testbed.nodes.recorder_node'])
def test_the_nodes_that_build_no_model_load_no_model_libraries(module):
    """The hydraulic controller and the recorder start fast: neither python-control, nor
    scipy.signal, nor numba (2-4 s of import here; docs/benchmarks.md, start-up)."""
    code = (f'import sys, {module}; print(" ".join(m for m in ("control", "scipy.signal", '
            '"numba") if m in sys.modules))')
    out = subprocess.run([sys.executable, '-c', code], cwd=REPO, capture_output=True, text=True,
                         timeout=120, check=True).stdout
    assert out.split() == []
