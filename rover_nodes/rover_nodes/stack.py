"""``stack``: run the whole node suite on one scenario, each node its own process, and summarise the run.

``ros2 run rover_nodes stack`` does what a launch file does (and what ``stack.launch.py`` does for
``ros2 launch`` users, from the same node list, :func:`stack_nodes`): it starts

* ``terrain_server`` (rover_nodes) with the scenario's terrain, written to a file in the run folder so that
  the map on ``/terrain`` is exactly the simulator's;
* ``sim`` (rover_nodes), the simulator standing in for the motors and tachometers, publishing ``/clock``;
* ``traction_controller`` (rover_nodes) with the chosen controller;
* ``posture_estimator`` and ``force_estimator`` (rover_nodes);

each from its ``share/<package>/config/<node>.yaml`` parameter file, with ``use_sim_time`` and the stack's
overrides. Executables are found the way ``ros2 run`` finds them, through the ament index
(``<prefix>/lib/<package>/<executable>``); where the index does not list a package (the core packages used
straight from a checkout) the node's module is run with this interpreter. Every node's output goes to
``<run folder>/<node>.log``.

The stack then publishes the desired speed on ``/cmd_vel``, follows the simulator's and the force estimator's
``/diagnostics``, prints progress, and when the simulated trial ends (goal reached, stalled, slid back, tipped
over, time limit) prints a summary: distance, outcome, largest wheel slip, least stability margin, energy, and
writes it as JSON. It stops every node with SIGINT (then SIGTERM, then SIGKILL) on the way out, also on Ctrl-C.
Exit status: 0 when the trial ended (whatever its outcome), 1 when a node failed or the run did not finish in
time, 2 for bad arguments, 130 on Ctrl-C.

Unless ``--no-bag``, the run is recorded, from before the first node starts, by ``bag record`` (the suite's
topics, :mod:`rover_nodes.bag_node`) into ``--bag`` (default ``$ROVER_BAG_DIR/run_<date>-<time>_<scenario>_
<controller>``, ``ROVER_BAG_DIR`` defaulting to ``bags``); ``--switch-controller T:NAME`` sets the traction
controller's ``controller`` parameter when the simulated time reaches ``T`` s, a switch the bag shows (the
controller's status on ``/diagnostics``, ``/parameter_events``).

Unless ``ROS_AUTOMATIC_DISCOVERY_RANGE`` (or the older ``ROS_LOCALHOST_ONLY``) is set, every process keeps
discovery to this machine (``LOCALHOST``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping, Sequence

from rover_traction.registry import CONTROLLER_NAMES

__all__ = ["StackOptions", "NodeLaunch", "RunSummary", "stack_nodes", "scenario_task", "write_terrain",
           "resolve_command", "bag_command", "recorder_command", "default_bag", "run_stack", "replay_run", "main",
           "DEFAULT_SCENARIO", "DEFAULT_CONTROLLER"]

#: The default scenario: see the README (the thesis's step-then-slope course is ``--scenario step_then_slope``).
DEFAULT_SCENARIO = "slope18_verge"
#: The default traction controller.
DEFAULT_CONTROLLER = "fuzzy"
_STOP_TIMEOUT_S = 10.0
_RECORDER_READY_TIMEOUT_S = 30.0


@dataclass(frozen=True)
class StackOptions:
    """What the stack runs.

    Attributes
    ----------
    scenario : str
        Task of :mod:`rover_traction.tasks` (``TASK_NAMES``).
    controller : str
        A traction controller, one of :data:`rover_traction.registry.CONTROLLER_NAMES`.
    geometry : str
        Geometry preset of every node.
    lockstep : bool
        The simulator steps as fast as the controller answers (otherwise paced by ``real_time_factor``).
    real_time_factor : float
        Simulated seconds per wall second when not in lockstep.
    control_rate_hz : float
        Simulator step and control rate, Hz.
    estimator_rate_hz : float
        Largest rate of the posture and force estimates, Hz.
    contact_model : str
        Contact model of the estimators' inverse kinematics (``exact`` or ``plane``).
    randomise : bool
        Randomise the simulated rover around nominal (friction, start, motors).
    seed : int
        Seed of the simulator.
    time_limit_s : float or None
        Simulated time allowed (None: the scenario's own).
    """

    scenario: str = DEFAULT_SCENARIO
    controller: str = DEFAULT_CONTROLLER
    geometry: str = "fsrl"
    lockstep: bool = False
    real_time_factor: float = 1.0
    control_rate_hz: float = 100.0
    estimator_rate_hz: float = 10.0
    contact_model: str = "plane"
    randomise: bool = False
    seed: int = 0
    time_limit_s: float | None = None

    def __post_init__(self) -> None:
        from rover_traction.tasks import TASK_NAMES

        if self.scenario not in TASK_NAMES:
            raise ValueError(f"scenario must be one of {', '.join(TASK_NAMES)}; got {self.scenario!r}")
        if self.controller not in CONTROLLER_NAMES:
            raise ValueError(f"controller must be one of {', '.join(CONTROLLER_NAMES)}; got {self.controller!r}")
        if self.contact_model not in ("exact", "plane"):
            raise ValueError(f"contact_model must be exact or plane; got {self.contact_model!r}")
        for name, lo, hi in (("real_time_factor", 0.01, 100.0), ("control_rate_hz", 1.0, 1000.0),
                             ("estimator_rate_hz", 0.1, 1000.0)):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and lo <= value <= hi):
                raise ValueError(f"{name} must be a number in [{lo}, {hi}]; got {value!r}")
        if self.time_limit_s is not None and not (math.isfinite(self.time_limit_s) and self.time_limit_s > 0):
            raise ValueError(f"time_limit_s must be > 0 s; got {self.time_limit_s!r}")


@dataclass(frozen=True)
class NodeLaunch:
    """One node of the stack: what ``ros2 run`` / a launch file's ``Node`` action is given.

    Attributes
    ----------
    name : str
        Node name.
    package, executable : str
        ``ros2 run PACKAGE EXECUTABLE``.
    module : str
        Python module with ``main()`` (used where the ament index does not list the package).
    parameters : dict
        Parameter overrides (applied after the parameter file).
    params_file : str
        Parameter file name in ``share/<package>/config``.
    """

    name: str
    package: str
    executable: str
    module: str
    parameters: Mapping[str, Any] = field(default_factory=dict)
    params_file: str = ""


def stack_nodes(options: StackOptions, terrain_file: str | os.PathLike[str], task=None) -> list[NodeLaunch]:
    """The nodes of the stack, in start order, with their parameters (the launch file uses the same list).

    Parameters
    ----------
    options : StackOptions
    terrain_file : path
        Terrain file the terrain server publishes (the scenario's terrain, :func:`write_terrain`).
    task : rover_traction.tasks.Task, optional
        The scenario's task, if already built (default: built here).

    Returns
    -------
    list of NodeLaunch
    """
    sim_time = {"use_sim_time": True}
    # In lockstep /clock goes out every 0.05 simulated s rather than every step: each Clock message wakes every
    # node that uses sim time, and those wake-ups, not the physics, bound the lockstep rate. Sample stamps stay
    # exact; only the nodes' own clocks (ages, status stamps) advance in 0.05 s steps.
    sim = {"clock_period_s": 0.05 if options.lockstep else 0.0,
           "scenario": options.scenario, "geometry": options.geometry, "lockstep": bool(options.lockstep),
           "real_time_factor": float(options.real_time_factor), "control_rate_hz": float(options.control_rate_hz),
           "randomise": bool(options.randomise), "seed": int(options.seed)}
    estimators = {**sim_time, "geometry": options.geometry, "contact_model": options.contact_model,
                  "rate_hz": float(options.estimator_rate_hz)}
    task = task if task is not None else scenario_task(options)
    # The force estimator's slip ratios are against the scenario's own friction.
    forces = {**estimators, "mu_static": float(task.mu_static), "mu_dynamic": float(task.mu_dynamic)}
    return [
        NodeLaunch("terrain_server", "rover_nodes", "terrain_server", "rover_nodes.terrain_server_node",
                   {"terrain": str(terrain_file)}, "terrain_server.yaml"),
        NodeLaunch("sim", "rover_nodes", "sim", "rover_nodes.sim_node", sim, "sim.yaml"),
        NodeLaunch("traction_controller", "rover_nodes", "traction_controller",
                   "rover_nodes.traction_controller_node",
                   {**sim_time, "controller": options.controller, "geometry": options.geometry,
                    "control_period_s": 1.0 / float(options.control_rate_hz)}, "traction_controller.yaml"),
        NodeLaunch("posture_estimator", "rover_nodes", "posture_estimator", "rover_nodes.posture_estimator_node",
                   estimators, "posture_estimator.yaml"),
        NodeLaunch("force_estimator", "rover_nodes", "force_estimator", "rover_nodes.force_estimator_node",
                   forces, "force_estimator.yaml"),
    ]


def scenario_task(options: StackOptions):
    """The scenario's task (rover_traction.tasks.make_task) for the options' scenario and geometry."""
    from rover_model.geometry import preset
    from rover_traction.tasks import make_task

    return make_task(options.scenario, geometry=preset(options.geometry))


def write_terrain(options: StackOptions, folder: Path, task=None) -> Path:
    """Write the scenario's terrain (of ``task`` if given, else built here) to ``folder/terrain.npz``; the path."""
    return (task if task is not None else scenario_task(options)).terrain.save(folder / "terrain.npz")


def _parameter_text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def resolve_command(node: NodeLaunch) -> list[str]:
    """The command line that runs a node like ``ros2 run``, with its parameter file and overrides.

    The executable is ``<prefix>/lib/<package>/<executable>`` of the ament index; where the index does not list
    the package, the node's module is run with this interpreter and no parameter file (the declared defaults
    are the file's).
    """
    args = ["--ros-args", "-r", f"__node:={node.name}"]
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_prefix, get_package_share_directory
        try:
            prefix = Path(get_package_prefix(node.package))
            exe = prefix / "lib" / node.package / node.executable
            if not exe.is_file():
                raise PackageNotFoundError(node.package)
            command = [str(exe)]
            config = Path(get_package_share_directory(node.package)) / "config" / node.params_file
            if node.params_file and config.is_file():
                args += ["--params-file", str(config)]
        except PackageNotFoundError:
            command = [sys.executable, "-m", node.module]
    except ImportError:
        command = [sys.executable, "-m", node.module]
    for key, value in node.parameters.items():
        args += ["-p", f"{key}:={_parameter_text(value)}"]
    return command + args


#: Node name of the stack's recorder.
RECORDER_NAME = "bag_recorder"


def bag_command(name: str, *args: str) -> list[str]:
    """The command line of the ``bag`` executable (node ``name``) with ``args`` (``record ...``, ``play ...``)."""
    command = resolve_command(NodeLaunch(name, "rover_nodes", "bag", "rover_nodes.bag_node"))
    at = command.index("--ros-args")
    return command[:at] + list(args) + command[at:]


def recorder_command(bag: Path, options: StackOptions, exclude: str = "") -> list[str]:
    """The run's recorder: ``bag record`` of the suite's topics (less ``exclude``, a regular expression) into
    ``bag``, the options in its custom data."""
    custom = [f"{k}={v}" for k, v in asdict(options).items()]
    return bag_command(RECORDER_NAME, "record", "-o", str(bag), "--storage-preset-profile", "zstd_fast",
                       "--progress-period", "10", "--exclude-regex", exclude, "--custom-data", *custom)


def default_bag(label: str) -> Path:
    """``$ROVER_BAG_DIR/run_<date>-<time>_<label>`` (``ROVER_BAG_DIR`` default ``bags``): where a run is recorded."""
    stamp = time.strftime("%Y_%m_%d-%H_%M_%S")
    return Path(os.environ.get("ROVER_BAG_DIR", "bags")) / f"run_{stamp}_{label}"


@dataclass(frozen=True)
class RunSummary:
    """What a run of the stack did.

    Attributes
    ----------
    scenario, controller : str
    outcome : str
        The simulator's outcome (``REACHED``, ``STALLED``, ``SLID_BACK``, ``TIPPED``, ``TIMEOUT``, ``NO_POSTURE``),
        or why the run stopped early (``INTERRUPTED``, ``NODE_FAILED``, ``NO_RESULT``).
    sim_time_s : float
        Simulated time at the end, s.
    wall_time_s : float
        Wall time from the start of the nodes, s.
    distance_m : float
        Distance driven along the heading, m.
    max_slip : float
        Largest kinematic wheel slip (0 rolling, 1 spinning or dragged).
    min_stability_margin : float
        Least force-angle stability margin seen (simulator and force estimator), normalised (1 on flat ground).
    energy_j : float
        Winding energy of the motors, J.
    real_time_factor : float
        Simulated seconds per wall second over the run.
    failed_nodes : tuple of str
        Nodes that exited on their own.
    """

    scenario: str
    controller: str
    outcome: str
    sim_time_s: float
    wall_time_s: float
    distance_m: float
    max_slip: float
    min_stability_margin: float
    energy_j: float
    real_time_factor: float
    failed_nodes: tuple[str, ...] = ()

    def text(self) -> str:
        """The summary as the few lines the stack prints."""
        return "\n".join([
            f"scenario {self.scenario}, controller {self.controller}: {self.outcome}",
            f"  distance             {self.distance_m:.3f} m",
            f"  simulated time       {self.sim_time_s:.2f} s ({self.wall_time_s:.1f} s wall, "
            f"{self.real_time_factor:.2f}x real time)",
            f"  max wheel slip       {self.max_slip:.3f}",
            f"  min stability margin {self.min_stability_margin:.3f}",
            f"  energy               {self.energy_j:.3f} J",
        ] + ([f"  failed nodes         {', '.join(self.failed_nodes)}"] if self.failed_nodes else []))


class _Monitor:
    """An rclpy node of the stack's own: publishes ``/cmd_vel`` and follows ``/diagnostics``."""

    def __init__(self, speed_m_s: float):
        import rclpy
        from rclpy.node import Node

        from rover_msgs_py.conversions import status_values, velocity_to_twist
        from rover_msgs_py.interface import CMD_VEL_TOPIC, DIAGNOSTICS_TOPIC, create_publisher, create_subscription

        self._rclpy = rclpy
        self._status_values = status_values
        self.node = Node("stack_monitor")
        self.sim: dict[str, str] = {}
        self.rover: dict[str, str] = {}
        self.min_margin = math.inf
        self._cmd = create_publisher(self.node, CMD_VEL_TOPIC)
        self._twist = velocity_to_twist(speed_m_s, 0.0)
        create_subscription(self.node, DIAGNOSTICS_TOPIC, self._on_diagnostics)
        self.node.create_timer(0.5, lambda: self._cmd.publish(self._twist))

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            values = self._status_values(status)
            if status.name.endswith(": simulator"):
                self.sim = values
            elif status.name.endswith(": rover"):
                self.rover = values
            margin = _number(values.get("stability_margin"))
            if margin is not None:
                self.min_margin = min(self.min_margin, margin)

    def follow_clock(self) -> None:
        """Keep ``self.clock_s``, the simulated time of ``/clock`` (for controller switches on time)."""
        from rover_msgs_py import interface
        from rover_msgs_py.conversions import seconds_from_stamp

        self.clock_s = 0.0
        interface.create_subscription(self.node, interface.CLOCK_TOPIC,
                                      lambda msg: setattr(self, "clock_s", seconds_from_stamp(msg.clock)))

    def set_controller(self, name: str) -> None:
        """Ask the traction controller to switch to ``name`` (``ros2 param set``; the reply is not awaited)."""
        from rclpy.parameter import Parameter

        from rover_msgs_py import interface

        if not hasattr(self, "_set_parameters"):
            self._set_parameters = interface.create_client(self.node, interface.CONTROLLER_SET_PARAMETERS_SERVICE)
        SetParameters = interface.SERVICES[interface.CONTROLLER_SET_PARAMETERS_SERVICE].srv_type
        self._set_parameters.call_async(SetParameters.Request(
            parameters=[Parameter("controller", value=name).to_parameter_msg()]))

    def recorder_ready(self, exclude: str = "") -> bool:
        """The recorder subscribes to every interface topic (but ``exclude``) that has a publisher, the
        simulator's and the two estimators' among them (an estimator publishes once its kernels are loaded)."""
        import re

        from rover_msgs_py.interface import JOINT_STATES_TOPIC, POSTURE_TOPIC, TOPICS, WHEEL_SLIP_TOPIC

        published = [t for t in TOPICS if self.node.count_publishers(t) and not (exclude and re.search(exclude, t))]
        return {JOINT_STATES_TOPIC, POSTURE_TOPIC, WHEEL_SLIP_TOPIC} <= set(published) and all(
            any(info.node_name == RECORDER_NAME for info in self.node.get_subscriptions_info_by_topic(t))
            for t in published)

    def resume_sim(self, timeout_s: float) -> bool:
        """Call ``/sim/pause`` with ``data: false``; whether the simulator said it runs."""
        from rover_msgs_py import interface

        srv_type = interface.SERVICES[interface.SIM_PAUSE_SERVICE].srv_type
        client = interface.create_client(self.node, interface.SIM_PAUSE_SERVICE)
        if not client.wait_for_service(timeout_sec=timeout_s):
            return False
        future = client.call_async(srv_type.Request(data=False))
        self._rclpy.spin_until_future_complete(self.node, future, timeout_sec=timeout_s)
        return future.done() and future.result().success

    def spin_once(self, timeout_s: float) -> None:
        self._rclpy.spin_once(self.node, timeout_sec=timeout_s)

    def close(self) -> None:
        self.node.destroy_node()


def _number(text: Any) -> float | None:
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def _launch(command: Sequence[str], log_path: Path, env: Mapping[str, str] | None = None) -> subprocess.Popen:
    """Start ``command`` with its output in ``log_path`` (after a ``$ command`` line), in a session of its own."""
    with open(log_path, "w") as log:
        log.write("$ " + " ".join(command) + "\n")
        log.flush()
        # Own session: a Ctrl-C in the terminal reaches the stack, which stops the nodes in order.
        return subprocess.Popen(list(command), stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True)


def _stop(processes: Mapping[str, subprocess.Popen]) -> None:
    """SIGINT every running node, then SIGTERM, then SIGKILL, each after a bounded wait."""
    for sig, wait_s in ((signal.SIGINT, _STOP_TIMEOUT_S), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
        running = [p for p in processes.values() if p.poll() is None]
        if not running:
            return
        for p in running:
            try:
                p.send_signal(sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline and any(p.poll() is None for p in running):
            time.sleep(0.05)


def _tail(path: Path, lines: int = 15) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return ""


def run_stack(options: StackOptions, *, run_dir: Path, progress_period_s: float = 5.0,
              wall_timeout_s: float | None = None, echo=print, bag: Path | None = None, bag_exclude: str = "",
              switches: Sequence[tuple[float, str]] = ()) -> RunSummary:
    """Start the nodes, run the scenario to its end and return the summary (the nodes are stopped on return).

    Parameters
    ----------
    options : StackOptions
    run_dir : Path
        Folder for the terrain file, the nodes' logs and ``summary.json``.
    progress_period_s : float
        Wall seconds between progress lines (0: none).
    wall_timeout_s : float, optional
        Give up after this many wall seconds (default: the simulated time limit over the real-time factor,
        times 3, plus 60 s).
    echo : callable(str)
        Where progress and the summary go.
    bag : Path, optional
        Record the run into this new bag folder (``bag record``, started before the nodes, stopped with them).
    bag_exclude : str
        Topics not to record (a regular expression; "" records every topic of the suite).
    switches : sequence of (float, str)
        ``(simulated time s, controller)``: switch the traction controller then.

    Returns
    -------
    RunSummary
    """
    import rclpy

    from rover_msgs_py.node_runtime import default_discovery_range

    run_dir.mkdir(parents=True, exist_ok=True)
    task = scenario_task(options)
    time_limit = options.time_limit_s or task.time_limit_s
    terrain_file = write_terrain(options, run_dir, task)
    nodes = stack_nodes(options, terrain_file, task)
    if bag is not None:   # the simulator waits, paused, until the recorder has every topic
        nodes = [replace(n, parameters={**n.parameters, "start_paused": True}) if n.name == "sim" else n
                 for n in nodes]
    if wall_timeout_s is None:
        pace = 1.0 if options.lockstep else options.real_time_factor
        wall_timeout_s = 3.0 * time_limit / pace + 60.0
    # This process's own participant (the monitor) and every node it starts.
    default_discovery_range()
    env = dict(os.environ)
    processes: dict[str, subprocess.Popen] = {}
    logs: dict[str, Path] = {}
    failed: list[str] = []
    outcome = "NO_RESULT"
    start = time.monotonic()
    rclpy.init()
    monitor = _Monitor(task.desired_wheel_speed_rad_s * task.geometry.wheel_radius_m)
    pending = sorted(switches)
    if pending:
        monitor.follow_clock()
    try:
        if bag is not None:
            logs[RECORDER_NAME] = run_dir / f"{RECORDER_NAME}.log"
            processes[RECORDER_NAME] = _launch(recorder_command(bag, options, bag_exclude), logs[RECORDER_NAME], env)
            echo(f"stack: recording the run into {bag}")
        for node in nodes:
            logs[node.name] = run_dir / f"{node.name}.log"
            processes[node.name] = _launch(resolve_command(node), logs[node.name], env)
        echo(f"stack: {len(nodes)} nodes started ({', '.join(n.name for n in nodes)}); logs in {run_dir}")
        echo(f"stack: scenario {options.scenario} ({task.terrain.name}), controller {options.controller}, "
             f"goal {task.goal_distance_m:.2f} m, time limit {time_limit:.0f} s, "
             + ("lockstep" if options.lockstep else f"real-time factor {options.real_time_factor:g}"))
        if bag is not None:
            deadline = time.monotonic() + _RECORDER_READY_TIMEOUT_S
            recorder = processes[RECORDER_NAME]
            while (not monitor.recorder_ready(bag_exclude) and time.monotonic() < deadline
                   and recorder.poll() is None):
                monitor.spin_once(0.1)
            if not monitor.recorder_ready(bag_exclude):
                echo(f"stack: the recorder did not subscribe to every topic in {_RECORDER_READY_TIMEOUT_S:.0f} s; "
                     "starting anyway")
            if not monitor.resume_sim(_STOP_TIMEOUT_S):
                echo("stack: the simulator did not resume (/sim/pause false)")
        last_progress = time.monotonic()
        while True:
            monitor.spin_once(0.1)
            for name, p in processes.items():
                if p.poll() is not None and name not in failed:
                    failed.append(name)
                    echo(f"stack: node {name} exited with status {p.returncode}; last lines of {logs[name]}:\n"
                         + _tail(logs[name]))
            if failed:
                outcome = "NODE_FAILED"
                break
            sim = monitor.sim
            sim_outcome = sim.get("outcome", "")
            sim_time = _number(sim.get("time_s")) or 0.0
            if sim_outcome and sim_outcome not in ("RUNNING", "running"):
                outcome = sim_outcome
                break
            while pending and monitor.clock_s >= pending[0][0]:
                at, controller = pending.pop(0)
                echo(f"stack: t = {monitor.clock_s:6.2f} s  switching the traction controller to {controller} "
                     f"(asked for {at:g} s)")
                monitor.set_controller(controller)
            if sim_time >= time_limit:
                outcome = "TIMEOUT"
                break
            now = time.monotonic()
            if now - start > wall_timeout_s:
                outcome = "NO_RESULT"
                echo(f"stack: no outcome after {wall_timeout_s:.0f} s wall; stopping")
                break
            if progress_period_s > 0 and now - last_progress >= progress_period_s:
                last_progress = now
                if sim:
                    rtf = _number(sim.get("real_time_factor"))
                    echo(f"stack: t = {sim_time:6.1f} s  distance {(_number(sim.get('distance_m')) or 0):.3f} m"
                         f" of {task.goal_distance_m:.2f} m  ("
                         + (f"{rtf:.1f}x real time" if rtf is not None else "real time factor unknown")
                         + f", watchdog {sim.get('watchdog', '?')})")
                else:
                    echo("stack: waiting for the simulator's status ...")
    except KeyboardInterrupt:
        outcome = "INTERRUPTED"
        echo("stack: interrupted; stopping the nodes")
    finally:
        wall = time.monotonic() - start
        sim = dict(monitor.sim)
        min_margin = monitor.min_margin
        monitor.close()
        rclpy.try_shutdown()
        _stop(processes)
    if bag is not None:
        if (bag / "metadata.yaml").is_file():
            echo(f"stack: the run is recorded in {bag} (bag info {bag})")
        else:
            echo(f"stack: the recorder wrote no bag; see {logs[RECORDER_NAME]}")
    sim_time = _number(sim.get("time_s")) or 0.0
    summary = RunSummary(
        scenario=options.scenario, controller=options.controller, outcome=outcome, sim_time_s=sim_time,
        wall_time_s=wall, distance_m=_number(sim.get("distance_m")) or 0.0,
        max_slip=_number(sim.get("max_slip")) or 0.0,
        min_stability_margin=min_margin if math.isfinite(min_margin) else float("nan"),
        energy_j=_number(sim.get("energy_j")) or 0.0,
        real_time_factor=sim_time / wall if wall > 0 else 0.0, failed_nodes=tuple(failed))
    (run_dir / "summary.json").write_text(json.dumps(asdict(summary), indent=2) + "\n")
    return summary


#: Estimate rates in a replay, Hz: every odometry message, and the force estimator's largest rate.
_REPLAY_RATES_HZ = {"posture_estimator": 1000.0, "force_estimator": 100.0}


def replay_run(recorded: Path, *, run_dir: Path, output: Path, rate: float = 1.0, echo=print,
               timeout_s: float = 60.0):
    """Play a recorded run into new posture and force estimators (no simulator, no controller); compare.

    The estimators get the run's parameters (the options the stack stored in the bag's custom data) and estimate
    as often as they can, so that they estimate at the stamps recorded; ``bag play`` plays the map, the clock and
    the simulator's sensors (the estimators use sim time: the recorded ``/clock``) and ``bag record`` keeps their
    estimates in ``output``; ``rate`` is the playback rate (below 1 for a bag of a lockstep run, whose messages
    came faster than the estimators estimate).  Returns :class:`rover_msgs_py.bag_report.EstimateComparison`, or
    None if a process failed.
    """
    import rclpy

    from rover_msgs_py.bag_metadata import read_metadata
    from rover_msgs_py.bag_report import compare_estimates
    from rover_msgs_py.interface import (CLOCK_TOPIC, IMU_TOPIC, JOINT_STATES_TOPIC, ODOM_TOPIC, POSTURE_TOPIC,
                                         TERRAIN_TOPIC, TOPICS, WHEEL_CONTACT_TOPICS)
    from rover_msgs_py.node_runtime import default_discovery_range

    inputs = (TERRAIN_TOPIC, CLOCK_TOPIC, JOINT_STATES_TOPIC, IMU_TOPIC, ODOM_TOPIC)
    meta = read_metadata(recorded)
    fields = {k: v for k, v in meta.custom_data.items() if k in ("scenario", "geometry", "contact_model")}
    options = StackOptions(**fields)
    estimators = [replace(n, parameters={**n.parameters, "rate_hz": _REPLAY_RATES_HZ[n.name]})
                  for n in stack_nodes(options, run_dir / "terrain.npz") if n.name in _REPLAY_RATES_HZ]
    outputs = [POSTURE_TOPIC, *WHEEL_CONTACT_TOPICS]
    commands = {RECORDER_NAME: bag_command(RECORDER_NAME, "record", "-o", str(output), "--progress-period", "0",
                                           "--topics", *[t for t in TOPICS if t not in inputs])}
    commands |= {n.name: resolve_command(n) for n in estimators}
    run_dir.mkdir(parents=True, exist_ok=True)
    default_discovery_range()
    processes: dict[str, subprocess.Popen] = {}

    def start(name, command):
        processes[name] = _launch(command, run_dir / f"{name}.log")

    rclpy.init()
    node = rclpy.create_node("stack_replay")
    try:
        for name, command in commands.items():
            start(name, command)
        echo(f"stack: replaying {recorded} into {', '.join(n.name for n in estimators)} ({options.scenario}, "
             f"{options.contact_model}); their estimates go to {output}")
        deadline = time.monotonic() + 30.0                  # the recorder subscribed to every estimate topic
        while time.monotonic() < deadline and not all(
                any(i.node_name == RECORDER_NAME for i in node.get_subscriptions_info_by_topic(t)) for t in outputs):
            rclpy.spin_once(node, timeout_sec=0.1)
        start("player", bag_command("bag_player", "play", str(recorded), "--topics", *inputs, "--delay", "1.0",
                                    "--rate", repr(rate)))
        processes["player"].wait(timeout=meta.duration_ns * 1e-9 / rate + timeout_s)
    except subprocess.TimeoutExpired:
        echo("stack: the replay did not end in time")
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        _stop(processes)
    failed = [name for name, p in processes.items() if p.returncode not in (0, -signal.SIGINT)]
    if failed:
        echo(f"stack: {', '.join(failed)} failed; see the logs in {run_dir}")
        return None
    return compare_estimates(recorded, output)


def _parser() -> argparse.ArgumentParser:
    from rover_traction.tasks import TASK_NAMES

    p = argparse.ArgumentParser(
        prog="stack", formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        description="Run the rover node suite (terrain server, simulator, traction controller, posture and force "
                    "estimators), each node its own process, on one scenario in simulated time; print progress "
                    "and a summary (distance, outcome, max slip, min stability margin, energy).")
    p.add_argument("--scenario", choices=TASK_NAMES, default=DEFAULT_SCENARIO, help="task to drive")
    p.add_argument("--controller", choices=CONTROLLER_NAMES, default=DEFAULT_CONTROLLER, help="traction controller")
    p.add_argument("--geometry", default="fsrl", help="rover geometry preset (fsrl, lsr1)")
    pace = p.add_mutually_exclusive_group()
    pace.add_argument("--lockstep", action="store_true",
                      help="step the simulator as fast as the controller answers")
    pace.add_argument("--real-time-factor", type=float, default=1.0,
                      help="simulated seconds per wall second (not with --lockstep)")
    p.add_argument("--control-rate-hz", type=float, default=100.0, help="simulator and control rate, Hz")
    p.add_argument("--time-limit-s", type=float, default=None, help="simulated time allowed (default: the task's)")
    p.add_argument("--randomise", action="store_true", help="randomise the rover around nominal")
    p.add_argument("--seed", type=int, default=0, help="seed of the simulator")
    p.add_argument("--run-dir", type=Path, default=None,
                   help="folder for logs, the terrain file and summary.json (default: a new temporary folder)")
    p.add_argument("--progress-period-s", type=float, default=5.0, help="wall seconds between progress lines")
    recording = p.add_mutually_exclusive_group()
    recording.add_argument("--bag", type=Path, default=None,
                           help="record the run into this new bag folder (default: $ROVER_BAG_DIR, else bags/, "
                                "run_<date>-<time>_<scenario>_<controller>)")
    recording.add_argument("--no-bag", action="store_true", help="do not record the run")
    p.add_argument("--bag-exclude", default="", metavar="REGEX", help="topics not to record (a regular expression)")
    p.add_argument("--switch-controller", action="append", default=[], metavar="T:NAME",
                   help="switch the traction controller to NAME at simulated time T s (repeatable)")
    p.add_argument("--replay", type=Path, default=None, metavar="BAG",
                   help="instead of a run: play a recorded run into new posture and force estimators (simulator "
                        "and controller off), record their estimates (--bag) and compare them with the recorded; "
                        "--real-time-factor is then the playback rate")
    return p


def _switch(text: str) -> tuple[float, str]:
    at, sep, name = text.partition(":")
    try:
        value = float(at)
    except ValueError:
        value = math.nan
    if not sep or not math.isfinite(value) or value < 0 or name not in _CONTROLLERS:
        raise ValueError(f"--switch-controller takes T:NAME with T >= 0 s and NAME one of {', '.join(_CONTROLLERS)}; "
                         f"got {text!r}")
    return value, name


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        options = StackOptions(scenario=args.scenario, controller=args.controller, geometry=args.geometry,
                               lockstep=args.lockstep, real_time_factor=args.real_time_factor,
                               control_rate_hz=args.control_rate_hz, randomise=args.randomise, seed=args.seed,
                               time_limit_s=args.time_limit_s)
        switches = [_switch(text) for text in args.switch_controller]
    except ValueError as error:
        print(f"stack: {error}", file=sys.stderr)
        return 2
    run_dir = args.run_dir or Path(tempfile.mkdtemp(prefix="rover_stack_"))
    if args.replay is not None:
        label = f"replay_{args.replay.name}"
    else:
        label = f"{options.scenario}_{options.controller}"
    bag = None if args.no_bag else (args.bag or default_bag(label))
    if bag is not None and (bag.exists() or bag.is_symlink()):
        print(f"stack: {bag} exists already; not overwriting it (choose another --bag, or --no-bag)", file=sys.stderr)
        return 2
    if args.replay is not None:
        from rover_msgs_py.errors import BagError
        if bag is None:
            print("stack: --replay records the new estimates; give --bag PATH (or leave the default), not --no-bag",
                  file=sys.stderr)
            return 2
        output = bag
        try:
            comparison = replay_run(args.replay, run_dir=run_dir, output=output, rate=args.real_time_factor,
                                    echo=lambda text: print(text, flush=True))
        except BagError as error:
            print(f"stack: {error}", file=sys.stderr)
            return 1
        if comparison is not None:
            print(comparison.text(), flush=True)
        return 0 if comparison is not None else 1
    summary = run_stack(options, run_dir=run_dir, progress_period_s=args.progress_period_s,
                        echo=lambda text: print(text, flush=True), bag=bag, bag_exclude=args.bag_exclude,
                        switches=switches)
    print(summary.text(), flush=True)
    print(f"stack: summary written to {run_dir / 'summary.json'}", flush=True)
    if summary.outcome == "INTERRUPTED":
        return 130
    return 1 if summary.outcome in ("NODE_FAILED", "NO_RESULT") else 0


if __name__ == "__main__":
    sys.exit(main())
