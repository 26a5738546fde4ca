"""The core libraries ``rover_model`` and ``rover_traction`` never need ROS.

Every module of both packages is walked, without exception: the ROS nodes live
in ``rover_nodes``.

Each check runs in a fresh interpreter (``sys.executable``, the venv's under
``scripts/test.sh``, where rclpy *is* installed), so modules loaded by other
tests cannot hide an import.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
CORE_PACKAGES = ('rover_model', 'rover_traction')

# Top-level module names that belong to ROS 2 (client library, middleware,
# interface packages, ament): none of them may be loaded by the core.
ROS_MODULE_CHECK = '''
def is_ros_module(name):
    top = name.split('.')[0]
    return (top in ('rclpy', 'rpyutils', 'ament_index_python', 'rmw_dds_common')
            or top.startswith(('rcl', 'rosidl'))
            or top.endswith(('_msgs', '_interfaces', '_srvs')))
'''

IMPORT_TOP_LEVEL = ROS_MODULE_CHECK + '''
import importlib, json, sys
importlib.import_module(sys.argv[1])
print(json.dumps(sorted(m for m in sys.modules if is_ros_module(m))))
'''

BLOCK_ROS = '''
import importlib.abc, sys


class BlockRos(importlib.abc.MetaPathFinder):
    """Make every ROS module unimportable, as on a machine without ROS."""

    def find_spec(self, name, path=None, target=None):
        if is_ros_module(name):
            raise ModuleNotFoundError(f'No module named {name!r} (blocked: ROS-free check)', name=name)
        return None


sys.meta_path.insert(0, BlockRos())
'''

IMPORT_EVERY_MODULE = ROS_MODULE_CHECK + BLOCK_ROS + '''
import importlib, json, pkgutil

name = sys.argv[1]
errors = {}
package = importlib.import_module(name)
modules = [name]
for info in pkgutil.walk_packages(package.__path__, name + '.',
                                  onerror=lambda n: errors.setdefault(n, repr(sys.exc_info()[1]))):
    if info.name.rsplit('.', 1)[-1] == '__main__':
        continue
    modules.append(info.name)
    try:
        importlib.import_module(info.name)
    except Exception as exc:  # reported, not raised: one bad module must not hide the others
        errors[info.name] = f'{type(exc).__name__}: {exc}'
loaded = sorted(m for m in sys.modules if is_ros_module(m))
print(json.dumps({'modules': modules, 'errors': errors, 'ros_loaded': loaded}))
'''

PROBE_BLOCK = ROS_MODULE_CHECK + BLOCK_ROS + '''
import importlib, json
try:
    importlib.import_module(sys.argv[1])
    outcome = 'imported'
except ModuleNotFoundError as exc:
    outcome = str(exc)
print(json.dumps(outcome))
'''


def _run_python(code, argument):
    """Run ``code`` with ``sys.argv[1] == argument`` in a fresh interpreter; return its JSON.

    The working tree's core packages come first on the child's ``sys.path``.
    """
    env = dict(os.environ)
    roots = [str(REPO_ROOT / pkg) for pkg in ('rover_model', 'rover_traction')]
    env['PYTHONPATH'] = os.pathsep.join(roots + [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p])
    env['MPLBACKEND'] = 'Agg'
    completed = subprocess.run([sys.executable, '-c', code, argument], cwd=REPO_ROOT, env=env,
                               capture_output=True, text=True, timeout=120)
    assert completed.returncode == 0, (
        f'interpreter exited with {completed.returncode}:\n{completed.stderr}')
    return json.loads(completed.stdout.strip().splitlines()[-1])


def _module_files(package):
    """Dotted names of the ``.py`` files under ``<package>/<package>/``, from the file system."""
    base = REPO_ROOT / package
    names = []
    for path in sorted((base / package).rglob('*.py')):
        if '__pycache__' in path.parts:
            continue
        parts = list(path.relative_to(base).with_suffix('').parts)
        if parts[-1] == '__init__':
            parts.pop()
        names.append('.'.join(parts))
    return names


@pytest.mark.parametrize('package', CORE_PACKAGES)
def test_package_is_a_regular_package(package):
    init = REPO_ROOT / package / package / '__init__.py'
    assert init.is_file(), (
        f'{init} is missing: setup.py uses find_packages(), which installs only folders with __init__.py')


@pytest.mark.parametrize('package', CORE_PACKAGES)
def test_every_module_file_is_inside_a_package(package):
    # find_packages() skips folders without __init__.py: their modules would not be installed.
    base = REPO_ROOT / package
    for path in (base / package).rglob('*.py'):
        if '__pycache__' in path.parts:
            continue
        for folder in path.relative_to(base).parents:
            if folder != Path('.'):
                assert (base / folder / '__init__.py').is_file(), (
                    f'{path} is in {base / folder}, which has no __init__.py, so it would not be installed')


@pytest.mark.parametrize('package', CORE_PACKAGES)
def test_import_does_not_load_ros(package):
    loaded = _run_python(IMPORT_TOP_LEVEL, package)
    assert loaded == [], f'importing {package} loaded ROS modules: {loaded}'


@pytest.mark.parametrize('package', CORE_PACKAGES)
def test_every_module_imports_without_ros(package):
    result = _run_python(IMPORT_EVERY_MODULE, package)
    assert result['errors'] == {}, f'modules of {package} that fail to import without ROS: {result["errors"]}'
    assert result['ros_loaded'] == []
    # walk_packages must have reached every module file (no module left untested).
    expected = {name for name in _module_files(package)
                if not name.endswith('.__main__')}
    assert set(result['modules']) == expected


@pytest.mark.parametrize('module, is_ros', [
    ('rclpy', True), ('rclpy.node', True), ('std_msgs.msg', True), ('rcl_interfaces', True),
    ('builtin_interfaces', True), ('rosidl_runtime_py', True), ('ament_index_python', True),
    ('rover_model', False), ('rover_traction', False), ('numpy', False), ('scipy', False),
    ('yaml', False), ('rosbags', False), ('mcap', False),
])
def test_ros_module_names_are_recognised(module, is_ros):
    namespace = {}
    exec(ROS_MODULE_CHECK, namespace)
    assert namespace['is_ros_module'](module) is is_ros


@pytest.mark.parametrize('module', ['rclpy', 'std_msgs.msg'])
def test_ros_block_stops_ros_imports(module):
    # Where rclpy is installed (the venv), the blocking finder must still stop it.
    outcome = _run_python(PROBE_BLOCK, module)
    assert 'blocked: ROS-free check' in outcome


def test_ros_block_lets_other_imports_through():
    assert _run_python(PROBE_BLOCK, 'numpy') == 'imported'
