"""The four ament_python packages: manifests, setup files, colcon workspace, install tree.

The install-tree checks read ``ros_ws/install`` as ``scripts/setup.sh`` built it
(``colcon build --symlink-install``); one further check builds the workspace
afresh without ``--symlink-install`` into a temporary folder, as a user's plain
``colcon build`` would.
"""

import configparser
import json
import os
import re
import shlex
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
ROS_WS = REPO_ROOT / 'ros_ws'
PACKAGES = ('rover_model', 'rover_traction', 'rover_msgs_py', 'rover_nodes')

EXEC_DEPENDS = {
    'rover_model': {'python3-numpy', 'python3-scipy', 'python3-yaml'},
    'rover_traction': {'rover_model', 'python3-numpy', 'python3-scipy'},
    'rover_msgs_py': {'rclpy', 'std_msgs', 'sensor_msgs', 'geometry_msgs', 'nav_msgs',
                      'diagnostic_msgs', 'visualization_msgs', 'rosgraph_msgs',
                      'builtin_interfaces', 'rover_model', 'std_srvs'},
    'rover_nodes': {'rclpy', 'rover_model', 'rover_traction', 'rover_msgs_py', 'rcl_interfaces', 'diagnostic_msgs',
                    'ament_index_python', 'launch', 'launch_ros'},
}

# Executables that `ros2 run <package> <name>` must find (console_scripts).
EXECUTABLES = {
    'rover_model': ['posture_demo', 'statics_figures'],
    'rover_traction': ['rover-eval'],
    'rover_nodes': ['terrain_server', 'sim', 'traction_controller', 'posture_estimator', 'force_estimator', 'stack',
                    'bag'],
}

EMAIL = re.compile(r'^[A-Za-z0-9._%+-]+@[A-Za-z0-9-]+(\.[A-Za-z0-9-]+)*\.[A-Za-z]{2,}$')


def _manifest(package):
    return ET.parse(REPO_ROOT / package / 'package.xml').getroot()


def _sourced(install, command, env=None):
    """Run ``command`` in bash after ``. install/setup.bash``; return the completed process."""
    base = dict(os.environ if env is None else env)
    # The environment must come from setup.bash alone, not from the caller.
    for name in ('AMENT_PREFIX_PATH', 'COLCON_PREFIX_PATH'):
        base.pop(name, None)
    base['MPLBACKEND'] = 'Agg'
    script = f'. {shlex.quote(str(install / "setup.bash"))} && {command}'
    return subprocess.run(['bash', '-c', script], cwd=install.parent, env=base,
                          capture_output=True, text=True, timeout=120)


# --- manifests and setup files ------------------------------------------------

@pytest.mark.parametrize('package', PACKAGES)
def test_package_xml_is_format_3_ament_python(package):
    root = _manifest(package)
    assert root.tag == 'package'
    assert root.get('format') == '3'
    assert root.findtext('name') == package
    assert re.fullmatch(r'\d+\.\d+\.\d+', root.findtext('version'))
    assert root.findtext('license') == 'Apache-2.0'
    assert root.findtext('description').strip()
    maintainers = root.findall('maintainer')
    assert maintainers and all(EMAIL.match(m.get('email', '')) for m in maintainers)
    assert root.findtext('export/build_type') == 'ament_python'


@pytest.mark.parametrize('package', PACKAGES)
def test_package_xml_exec_depends(package):
    depends = {e.text for e in _manifest(package).findall('exec_depend')}
    assert depends == EXEC_DEPENDS[package]


@pytest.mark.parametrize('package', PACKAGES)
def test_package_xml_is_valid_for_catkin_pkg(package, unavailable):
    # catkin_pkg is the parser colcon-ros uses; a manifest it rejects makes colcon
    # treat the folder as a plain Python package.
    try:
        from catkin_pkg.package import parse_package
    except ImportError:
        unavailable('catkin_pkg is not installed; ./scripts/setup.sh installs it with colcon')
    parsed = parse_package(str(REPO_ROOT / package / 'package.xml'))
    parsed.validate()
    assert parsed.name == package
    assert parsed.package_format == 3
    assert {d.name for d in parsed.exec_depends} == EXEC_DEPENDS[package]


@pytest.mark.parametrize('package', PACKAGES)
def test_setup_cfg_puts_scripts_where_ros2_run_looks(package):
    config = configparser.ConfigParser(interpolation=None)
    config.read(REPO_ROOT / package / 'setup.cfg')
    assert config.get('develop', 'script_dir') == f'$base/lib/{package}'
    assert config.get('install', 'install_scripts') == f'$base/lib/{package}'


@pytest.mark.parametrize('package', PACKAGES)
def test_resource_marker_is_empty_file(package):
    marker = REPO_ROOT / package / 'resource' / package
    assert marker.is_file()
    assert marker.stat().st_size == 0


@pytest.mark.parametrize('package', PACKAGES)
def test_setup_py_name_and_version_match_manifest(package):
    completed = subprocess.run([sys.executable, 'setup.py', '--name', '--version'],
                               cwd=REPO_ROOT / package, capture_output=True, text=True, timeout=60)
    assert completed.returncode == 0, completed.stderr
    name, version = completed.stdout.split()[-2:]
    assert name == package
    assert version == _manifest(package).findtext('version')


# --- the colcon workspace -----------------------------------------------------

@pytest.mark.parametrize('package', PACKAGES)
def test_ros_ws_src_is_relative_link_to_package(package):
    link = ROS_WS / 'src' / package
    assert link.is_symlink()
    assert os.readlink(link) == f'../../{package}'
    assert link.resolve() == (REPO_ROOT / package).resolve()


def test_ros_ws_ignores_build_products():
    ignored = (ROS_WS / '.gitignore').read_text().split()
    assert {'build/', 'install/', 'log/'} <= set(ignored)


@pytest.mark.ros
def test_colcon_lists_four_ament_python_packages(colcon_exe):
    completed = subprocess.run([colcon_exe, 'list', '--topological-order'], cwd=ROS_WS,
                               capture_output=True, text=True, timeout=60)
    assert completed.returncode == 0, completed.stderr
    rows = [line.split('\t') for line in completed.stdout.splitlines() if line.strip()]
    assert {name: (path, kind) for name, path, kind in rows} == {
        pkg: (f'src/{pkg}', '(ros.ament_python)') for pkg in PACKAGES}
    order = [name for name, _, _ in rows]
    # exec_depends give the build order: the core first, the node package last.
    assert order[0] == 'rover_model'
    assert order[-1] == 'rover_nodes'
    assert order.index('rover_msgs_py') < order.index('rover_nodes')
    assert order.index('rover_traction') < order.index('rover_nodes')


# --- the install tree built by scripts/setup.sh -------------------------------

@pytest.mark.ros
@pytest.mark.parametrize('package', PACKAGES)
def test_install_tree_has_ament_index_marker_and_manifest(package, ros_ws_install):
    prefix = ros_ws_install / package
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / package).is_file()
    assert (prefix / 'share' / package / 'package.xml').is_file()


@pytest.mark.ros
def test_sourced_setup_bash_lets_ament_index_find_packages(ros_ws_install):
    code = ('import json; from ament_index_python.packages import get_package_prefix, '
            'get_package_share_directory as share; '
            f'print(json.dumps({{p: [get_package_prefix(p), share(p)] for p in {list(PACKAGES)!r}}}))')
    completed = _sourced(ros_ws_install, f'{shlex.quote(sys.executable)} -c {shlex.quote(code)}')
    assert completed.returncode == 0, completed.stderr
    found = json.loads(completed.stdout.strip().splitlines()[-1])
    for package in PACKAGES:
        prefix, share = (Path(p).resolve() for p in found[package])
        assert prefix == (ros_ws_install / package).resolve()
        assert share == prefix / 'share' / package


@pytest.mark.ros
@pytest.mark.parametrize('package, executable',
                         [(pkg, exe) for pkg, exes in EXECUTABLES.items() for exe in exes])
def test_executable_is_where_ros2_run_looks(package, executable, ros_ws_install):
    # `ros2 run` runs <prefix>/lib/<package>/<executable>, prefix from the ament index.
    path = ros_ws_install / package / 'lib' / package / executable
    assert path.is_file(), f'{path} is missing'
    assert os.access(path, os.X_OK)
    interpreter = path.read_text().splitlines()[0].removeprefix('#!').split()[0]
    assert os.access(interpreter, os.X_OK), f'{path} names {interpreter}, which is not executable'


@pytest.mark.ros
def test_posture_demo_runs_like_ros2_run(ros_ws_install):
    # What `ros2 run rover_model posture_demo` does: prefix from the ament index, then exec.
    if not (REPO_ROOT / 'rover_model' / 'rover_model' / 'demo.py').is_file():
        pytest.skip('rover_model/rover_model/demo.py does not exist yet')
    find_prefix = ('from ament_index_python.packages import get_package_prefix; '
                   'print(get_package_prefix("rover_model"))')
    command = (f'prefix="$({shlex.quote(sys.executable)} -c {shlex.quote(find_prefix)})" '
               '&& "$prefix/lib/rover_model/posture_demo"')
    completed = _sourced(ros_ws_install, command)
    assert completed.returncode == 0, (
        f'posture_demo exited with {completed.returncode}:\n{completed.stdout}\n{completed.stderr}')


# --- a plain (copying) colcon build -------------------------------------------

@pytest.fixture(scope='module')
def plain_install(tmp_path_factory, colcon_exe):
    """Install base of ``colcon build`` without ``--symlink-install``, in a temporary folder."""
    base = tmp_path_factory.mktemp('plain_colcon')
    completed = subprocess.run(
        [colcon_exe, 'build', '--base-paths', str(ROS_WS / 'src'),
         '--build-base', str(base / 'build'), '--install-base', str(base / 'install')],
        cwd=base, env={**os.environ, 'COLCON_LOG_PATH': str(base / 'log')},
        capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0, completed.stdout + completed.stderr
    return base / 'install'


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize('package', PACKAGES)
def test_plain_build_installs_package_files(package, plain_install):
    prefix = plain_install / package
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / package).is_file()
    assert (prefix / 'share' / package / 'package.xml').is_file()
    site = prefix / 'lib' / f'python{sys.version_info.major}.{sys.version_info.minor}' / 'site-packages'
    source = REPO_ROOT / package / package
    for module in source.rglob('*.py'):
        if '__pycache__' not in module.parts:
            assert (site / package / module.relative_to(source)).is_file(), f'{module} not installed'
    for folder, pattern in (('config', '*.yaml'), ('launch', '*.py')):
        for data in (REPO_ROOT / package / folder).glob(pattern):
            assert (prefix / 'share' / package / folder / data.name).is_file(), f'{data} not installed'
    for executable in EXECUTABLES.get(package, []):
        assert os.access(prefix / 'lib' / package / executable, os.X_OK)


# --- scripts and CI -----------------------------------------------------------

@pytest.mark.parametrize('script', ['scripts/setup.sh', 'scripts/run.sh', 'scripts/test.sh', '.ci/run'])
def test_script_is_executable_bash(script):
    path = REPO_ROOT / script
    assert os.access(path, os.X_OK), f'{script} is not executable'
    assert path.read_text().startswith('#!/usr/bin/env bash\n')
    completed = subprocess.run(['bash', '-n', str(path)], capture_output=True, text=True, timeout=30)
    assert completed.returncode == 0, completed.stderr


def test_ci_runs_the_readme_test_command():
    readme = (REPO_ROOT / 'README.md').read_text()
    quick_start = readme.split('## Quick start', 1)[1].split('\n## ', 1)[0]
    commands = re.findall(r'^(\./scripts/\S+)', quick_start.split('```bash', 1)[1].split('```', 1)[0], re.M)
    assert commands == ['./scripts/run.sh', './scripts/test.sh']
    ci_commands = [line.strip() for line in (REPO_ROOT / '.ci' / 'run').read_text().splitlines()
                   if line.strip() and not line.lstrip().startswith('#')]
    assert 'exec ./scripts/test.sh' in ci_commands


def test_requirements_are_pinned_exactly():
    lines = [line.split('#', 1)[0].strip()
             for line in (REPO_ROOT / 'requirements.txt').read_text().splitlines()]
    requirements = [line for line in lines if line]
    pin = re.compile(r'^[A-Za-z0-9][A-Za-z0-9._-]*(\[[A-Za-z0-9,._-]+\])?==[0-9][0-9A-Za-z.+!-]*$')
    assert [r for r in requirements if not pin.match(r)] == []
    names = {re.split(r'[\[=]', r, maxsplit=1)[0].lower().replace('_', '-') for r in requirements}
    assert len(names) == len(requirements), 'a requirement is listed twice'
    assert {'ros-jazzy-rclpy', 'ros-jazzy-common-interfaces', 'numpy', 'scipy', 'pyyaml',
            'matplotlib', 'mcap', 'rosbags', 'pytest', 'colcon-common-extensions',
            'scikit-fuzzy'} <= names
    assert 'ros-jazzy-rclpy[fastrtps]==7.1.6' in requirements
    assert 'ros-jazzy-common-interfaces==5.3.6' in requirements


# --- the test-session environment (tests/conftest.py) -------------------------

@pytest.mark.parametrize('preset, expected_range, expected_domain', [
    ({}, 'LOCALHOST', None),
    ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_DOMAIN_ID': '7'}, 'SUBNET', 7),
])
def test_conftest_sets_session_defaults(preset, expected_range, expected_domain):
    # Loading tests/conftest.py sets discovery and domain defaults, keeping the caller's values.
    env = {k: v for k, v in os.environ.items()
           if k not in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID')}
    env.update(preset)
    code = ('import os, runpy, sys; runpy.run_path(sys.argv[1]); '
            'print(os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"], os.environ["ROS_DOMAIN_ID"])')
    completed = subprocess.run([sys.executable, '-c', code, str(REPO_ROOT / 'tests' / 'conftest.py')],
                               env=env, capture_output=True, text=True, timeout=60)
    assert completed.returncode == 0, completed.stderr
    discovery_range, domain_id = completed.stdout.split()
    assert discovery_range == expected_range
    if expected_domain is None:
        assert 1 <= int(domain_id) <= 101
    else:
        assert int(domain_id) == expected_domain


_DOMAINS_SEEN = {}


@pytest.mark.parametrize('attempt', range(5))
def test_each_test_gets_its_own_domain(attempt, ros_env, ros_domain_id):
    assert ros_env['ROS_DOMAIN_ID'] == os.environ['ROS_DOMAIN_ID'] == str(ros_domain_id)
    assert ros_env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert 1 <= ros_domain_id <= 101
    assert ros_domain_id not in _DOMAINS_SEEN.values(), f'domain {ros_domain_id} handed out twice'
    _DOMAINS_SEEN[attempt] = ros_domain_id


@pytest.mark.ros
def test_ros_env_reaches_rclpy_and_ament_index(ros_env, ros_ws_install):
    code = ('import json, rclpy; from ament_index_python.packages import get_package_prefix; '
            'rclpy.init(); context = rclpy.get_default_context(); '
            'print(json.dumps([context.get_domain_id(), get_package_prefix("rover_nodes")])); '
            'rclpy.shutdown()')
    completed = subprocess.run([sys.executable, '-c', code], env=ros_env,
                               capture_output=True, text=True, timeout=60)
    assert completed.returncode == 0, completed.stderr
    domain_id, prefix = json.loads(completed.stdout.strip().splitlines()[-1])
    assert domain_id == int(ros_env['ROS_DOMAIN_ID'])
    assert Path(prefix).resolve() == (ros_ws_install / 'rover_nodes').resolve()
