"""What the ROS 2 integration tests share: installed executables started as ``ros2 run`` starts them, their
clean or refused exits, and the test's own rclpy node.

``ros2 run <package> <executable>`` is not installed here; :class:`InstalledProcesses` does what it does: in an
environment sourced from ``ros_ws/install/setup.bash``, it asks the ament index for the package prefix and runs
``<prefix>/lib/<package>/<executable>`` (bash ``exec``s it, so the process id is the executable's).  The
``installed`` fixture of ``tests/conftest.py`` gives one per test and stops what is left at teardown.

:class:`GraphClient` is the rest of the graph: an rclpy node in a context of its own on the test's ROS domain
(the ``graph_client`` fixture builds and closes it), with spinning bounded by deadlines and the parameter
services called as ``ros2 param set/get`` call them.  Test files subclass it with their publishers and
subscriptions.

Nothing here imports rclpy at module level: it is imported when a client is built or :func:`ros_modules` is
called, that is in tests marked ``ros`` that were let run.
"""

import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

EXIT_TIMEOUT_S = 10.0
"""Default time a node has to exit after SIGINT / SIGTERM, or to be killed at teardown, s."""

REPLY_TIMEOUT_S = 10.0
"""Default time for a service to appear and reply, s."""


def launcher_script(install, package, executable):
    """The ``bash -c`` script that runs an installed executable as ``ros2 run`` does.

    Parameters
    ----------
    install : path-like
        The colcon install folder (``ros_ws/install``), holding ``setup.bash``.
    package, executable : str
        What ``ros2 run`` would be given.

    Returns
    -------
    str
        Run as ``bash -c <script> <executable> <args...>``: the arguments reach the executable.
    """
    find_prefix = ("from ament_index_python.packages import get_package_prefix; "
                   f"print(get_package_prefix({package!r}))")
    return (f'. {shlex.quote(str(Path(install) / "setup.bash"))} && '
            f'prefix="$({shlex.quote(sys.executable)} -c {shlex.quote(find_prefix)})" && '
            f'exec "$prefix/lib/{package}/{executable}" "$@"')


class InstalledProcesses:
    """The installed executables of one test, started like ``ros2 run``; their output in files.

    Parameters
    ----------
    env : dict
        The test's ROS environment (the ``ros_env`` fixture); the ament and colcon prefixes are dropped so that
        sourcing ``setup.bash`` alone finds the packages, as in a user's shell.
    install : path-like
        The colcon install folder.
    workdir : path-like
        Working directory of the processes and folder of their output files.
    """

    def __init__(self, env, install, workdir):
        self.env = {k: v for k, v in env.items() if k not in ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH")}
        self.install = Path(install)
        self.workdir = Path(workdir)
        self.processes = []

    def run(self, package, executable, *args):
        """Start ``executable`` of ``package`` with ``args``; a `subprocess.Popen` with ``log()`` and ``name``.

        ``log()`` returns what the process wrote so far, stdout then stderr.
        """
        index = len(self.processes)
        out = self.workdir / f"{executable}{index}.out"
        err = self.workdir / f"{executable}{index}.err"
        with open(out, "w") as fout, open(err, "w") as ferr:
            process = subprocess.Popen(["bash", "-c", launcher_script(self.install, package, executable),
                                        executable, *args], env=self.env, cwd=self.workdir, stdout=fout,
                                       stderr=ferr)
        process.name = executable
        process.log = lambda: out.read_text(errors="replace") + err.read_text(errors="replace")
        self.processes.append(process)
        return process

    def node(self, package, executable):
        """A callable ``start(*ros_args) -> Popen`` running a node with ``--ros-args`` and ``ros_args``."""
        def start(*ros_args):
            return self.run(package, executable, *(["--ros-args", *ros_args] if ros_args else []))
        return start

    def kill_all(self, interrupt_timeout_s=2 * EXIT_TIMEOUT_S, kill_timeout_s=EXIT_TIMEOUT_S):
        """Stop every process still running: SIGINT, then SIGKILL after ``interrupt_timeout_s``; reap them.

        SIGINT first, so that a process which runs nodes in sessions of their own (``stack``) stops them rather
        than leaving them running after the test.
        """
        running = [p for p in self.processes if p.poll() is None]
        for process in running:
            process.send_signal(signal.SIGINT)
        deadline = time.monotonic() + interrupt_timeout_s
        while time.monotonic() < deadline and any(p.poll() is None for p in running):
            time.sleep(0.05)
        for process in running:
            if process.poll() is None:
                process.kill()
                process.wait(timeout=kill_timeout_s)


def node_fixture(package, executable):
    """A fixture giving ``start(*ros_args) -> Popen``: a node of ``package`` started as ``ros2 run`` starts it.

    Assign it, in a test module, to the fixture's name: ``start_node = node_fixture("rover_nodes", "sim")``.
    Started through the ``installed`` fixture: stopped at teardown if still running.
    """
    @pytest.fixture
    def start(installed):
        return installed.node(package, executable)
    return start


def _exit_code(process, timeout_s, what_if_running):
    """The exit status of ``process`` within ``timeout_s``; the test fails with ``what_if_running`` otherwise."""
    try:
        return process.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{getattr(process, 'name', 'the process')} {what_if_running}")


def stop(process, signum, timeout_s=EXIT_TIMEOUT_S):
    """Send ``signum`` and check a clean exit: status 0 within ``timeout_s``, no traceback in the output."""
    name = signal.Signals(signum).name
    process.send_signal(signum)
    code = _exit_code(process, timeout_s, f"did not exit within {timeout_s} s of {name}")
    log = process.log()
    assert code == 0, f"{process.name}: exit code {code} after {name}:\n{log}"
    assert "Traceback" not in log, log


def assert_refused_at_start(process, timeout_s, *phrases):
    """Check that a node given an invalid start value exits by itself with status 1 and the reason.

    Parameters
    ----------
    process : subprocess.Popen
        As started by :class:`InstalledProcesses` (with ``log()`` and ``name``).
    timeout_s : float
        Time it has to exit, s.
    *phrases : str
        Each must appear in its output; no traceback may.
    """
    code = _exit_code(process, timeout_s, f"kept running for {timeout_s} s with an invalid start value")
    log = process.log()
    assert code == 1, f"{process.name}: exit code {code}:\n{log}"
    for phrase in phrases:
        assert phrase in log, f"{phrase!r} not in the output:\n{log}"
    assert "Traceback" not in log, log


def values(status):
    """The key-value pairs of a ``diagnostic_msgs/DiagnosticStatus``, as a dict of strings."""
    return {kv.key: kv.value for kv in status.values}


def ros_modules(**extra):
    """A namespace of the modules ROS tests use, imported now: rclpy, the diagnostics messages, the interface.

    Holds ``rclpy``, ``DiagnosticArray``, ``DiagnosticStatus``, ``conv`` (:mod:`rover_msgs_py.conversions`),
    ``iface`` (:mod:`rover_msgs_py.interface`) and the keyword arguments.
    """
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from rover_msgs_py import conversions, interface

    return SimpleNamespace(rclpy=rclpy, DiagnosticArray=DiagnosticArray, DiagnosticStatus=DiagnosticStatus,
                           conv=conversions, iface=interface, **extra)


class GraphClient:
    """The test's rclpy node, in a context of its own on the test's domain.

    Parameters
    ----------
    domain_id : int
        The test's ROS domain (of ``ros_env``).
    name : str
        Node name.
    target : str, optional
        Name of the node under test, whose parameter services :meth:`set_parameter` and :meth:`get_parameters`
        call by default.
    spin_period_s : float, optional
        Longest wait of one spin of :meth:`spin_until`, s.
    reply_timeout_s : float, optional
        Time for a service to appear and reply, s.
    """

    def __init__(self, domain_id, name, *, target=None, spin_period_s=0.05, reply_timeout_s=REPLY_TIMEOUT_S):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.target = target
        self.spin_period_s = spin_period_s
        self.reply_timeout_s = reply_timeout_s
        self.statuses = []
        self._status_name = None
        self._parameter_clients = {}

    # ------------------------------------------------------------------------------------------ spinning
    def spin_until(self, predicate, timeout_s, process=None):
        """Spin until ``predicate()`` holds; False after ``timeout_s`` or once ``process`` has exited."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.rclpy.spin_once(self.node, executor=self.executor, timeout_sec=self.spin_period_s)
            if predicate():
                return True
            if process is not None and process.poll() is not None:
                return False
        return False

    def spin_for(self, duration_s, process=None):
        """Spin for ``duration_s`` (less if ``process`` exits)."""
        self.spin_until(lambda: False, duration_s, process)

    # ------------------------------------------------------------------------------------------ services
    def call(self, client, request):
        """Call a service (``client`` of this node) and spin until its reply; the response."""
        assert client.wait_for_service(timeout_sec=self.reply_timeout_s), f"{client.srv_name} is not offered"
        future = client.call_async(request)
        assert self.spin_until(future.done, self.reply_timeout_s), f"no reply from {client.srv_name}"
        return future.result()

    def _parameter_client(self, node, service):
        from rcl_interfaces.srv import GetParameters, SetParameters

        node = self.target if node is None else node
        key = (node, service)
        if key not in self._parameter_clients:
            srv_type = {"set_parameters": SetParameters, "get_parameters": GetParameters}[service]
            self._parameter_clients[key] = self.node.create_client(srv_type, f"/{node}/{service}")
        return self._parameter_clients[key]

    def set_parameter(self, name, value, node=None):
        """One ``SetParameters`` call (as ``ros2 param set``) on ``node`` (default the target); its result."""
        from rclpy.parameter import Parameter

        client = self._parameter_client(node, "set_parameters")
        request = client.srv_type.Request()
        request.parameters = [Parameter(name, value=value).to_parameter_msg()]
        (result,) = self.call(client, request).results
        return result

    def get_parameters(self, *names, node=None):
        """The values of ``names`` on ``node`` (default the target), by ``GetParameters`` (``ros2 param get``)."""
        from rclpy.parameter import parameter_value_to_python

        client = self._parameter_client(node, "get_parameters")
        request = client.srv_type.Request(names=list(names))
        return [parameter_value_to_python(v) for v in self.call(client, request).values]

    # ------------------------------------------------------------------------------------------ diagnostics
    def watch_status(self, name):
        """Subscribe to ``/diagnostics`` (the interface's QoS); statuses named ``name`` go to ``self.statuses``."""
        from diagnostic_msgs.msg import DiagnosticArray

        from rover_msgs_py.interface import DIAGNOSTICS_TOPIC, TOPICS

        self._status_name = name
        self.node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_diagnostics,
                                      TOPICS[DIAGNOSTICS_TOPIC].qos)

    def _on_diagnostics(self, msg):
        self.statuses += [s for s in msg.status if s.name == self._status_name]

    def wait_status(self, process, level=None, *, after=0, timeout_s=None, where=None, what="", **expected):
        """Spin until a watched status matches; the newest that does.

        Parameters
        ----------
        process : subprocess.Popen
            The node under test: the wait ends early if it exits; its output goes into the failure message.
        level : bytes, optional
            ``DiagnosticStatus`` level the status must have.
        after : int, optional
            Only statuses from this index of ``self.statuses`` on count.
        timeout_s : float, optional
            Default the reply timeout.
        where : callable, optional
            ``where(status) -> bool``, a further condition.
        what : str, optional
            What is awaited, for the failure message.
        **expected : str
            Values (as the status carries them, strings) the status must have.
        """
        def match(s):
            return ((level is None or s.level == level) and (where is None or where(s))
                    and all(values(s).get(k) == v for k, v in expected.items()))

        timeout_s = self.reply_timeout_s if timeout_s is None else timeout_s
        found = self.spin_until(lambda: any(match(s) for s in self.statuses[after:]), timeout_s, process)
        assert found, (f"no status{' ' + what if what else ''} with level {level!r} and {expected} (exit code "
                       f"{process.poll()}); the last: {[(s.level, s.message, values(s)) for s in self.statuses[-2:]]}"
                       f"\n{process.log()}")
        return next(s for s in reversed(self.statuses[after:]) if match(s))

    def close(self):
        """Destroy the node and shut its context down."""
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)
