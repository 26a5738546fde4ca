"""Benchmark of the closed loop over DDS: every node of the stack in its own process.

Run from the repository root (after ``./scripts/setup.sh``)::

    . ros_ws/install/setup.bash
    ROS_DOMAIN_ID=42 .venv/bin/python bench/bench_ros_loop.py [--lockstep-sim-s 60] [--realtime-s 300]

Targets (issue): lockstep at 50 Hz control at least 10x real time; at 1x real time no missed control period over
5 minutes; latency from tachometer sample to torque command (p50, p99); CPU per node.

Runs of the stack's nodes (terrain server, simulator, traction controller, posture and force estimators, the
same command lines as ``rover_nodes stack``), on the flat course with the fuzzy controller, trials restarting
at the goal (``on_finish:=reset``):

1. lockstep at ``--rate-hz`` for ``--lockstep-sim-s`` simulated seconds (the simulator's ``clock_s``, which keeps
   increasing over restarts): simulated over wall time, once per executor of ``--executors`` (``ROVER_EXECUTOR``
   of every node; the first is the nodes' default), and each node's CPU;
2. real time (factor 1) at ``--rate-hz`` for ``--realtime-s`` wall seconds, with the default executor: the
   simulator's ``missed_periods`` and ``late_steps``, the latency from each ``/joint_states`` sample to the next
   torque command as this process receives them (both messages cross the same DDS path to it), and each node's CPU
   time (``/proc``) over the run.

In lockstep this process takes only the simulator's status (1 Hz), so that it does not compete with the loop.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CLK_TCK = os.sysconf("SC_CLK_TCK")


def _cpu_s(pid: int) -> float:
    """User + system CPU time of a process and its waited-for children, s."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return float("nan")
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def _start(options, run_dir: Path, sim_overrides=None, executor=None):
    from dataclasses import replace

    from rover_msgs_py.node_runtime import EXECUTOR_VARIABLE
    from rover_nodes.stack import resolve_command, stack_nodes, write_terrain

    terrain = write_terrain(options, run_dir)
    env = dict(os.environ)                       # discovery range defaulted in main()
    if executor is not None:
        env[EXECUTOR_VARIABLE] = executor
    procs = {}
    for node in stack_nodes(options, terrain):
        if node.name == "sim" and sim_overrides:
            node = replace(node, parameters={**node.parameters, **sim_overrides})
        log = open(run_dir / f"{node.name}.log", "w")
        procs[node.name] = subprocess.Popen(resolve_command(node), stdout=log, stderr=subprocess.STDOUT, env=env,
                                            start_new_session=True)
    return procs


def _stop(procs) -> None:
    import signal

    for p in procs.values():
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    deadline = time.monotonic() + 15
    for name, p in procs.items():
        try:
            code = p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
            print(f"  bench_ros_loop: {name} did not stop within 15 s of SIGINT; killed", file=sys.stderr)
        else:
            if code != 0:
                print(f"  bench_ros_loop: {name} exited with status {code}", file=sys.stderr)


class _Probe:
    def __init__(self):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from rover_msgs_py import interface

        self.rclpy = rclpy
        self.node = rclpy.create_node("bench_ros_loop")
        self.sim: dict[str, str] = {}
        self.samples: list[float] = []
        self.commands: list[float] = []
        self.node.create_subscription(DiagnosticArray, interface.DIAGNOSTICS_TOPIC, self._diag,
                                      interface.RELIABLE_QOS)
        self._loop_types = (interface, JointState, Float64MultiArray)

    def watch_loop(self):
        """Also take every sample and command (the real-time run's latency)."""
        interface, joint_state, command = self._loop_types
        self.node.create_subscription(joint_state, interface.JOINT_STATES_TOPIC,
                                      lambda m: self.samples.append(time.perf_counter()), interface.RELIABLE_QOS)
        self.node.create_subscription(command, interface.WHEEL_EFFORT_COMMAND_TOPIC,
                                      lambda m: self.commands.append(time.perf_counter()), interface.COMMAND_QOS)

    def _diag(self, msg):
        for s in msg.status:
            if s.name.endswith(": simulator"):
                self.sim = {kv.key: kv.value for kv in s.values}

    def spin_until(self, predicate, timeout_s):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
            if predicate():
                return True
        return False

    def sim_time(self) -> float:
        """The simulator's clock, s (monotonic over trial restarts)."""
        try:
            return float(self.sim.get("clock_s", "nan"))
        except ValueError:
            return float("nan")


@contextlib.contextmanager
def _probe_session():
    """rclpy initialised with a new probe for one run, shut down after it.

    Each run has its own DDS participant: a probe kept from a run of the events executor slowed the next run of
    the Python executor about threefold (seen here, not explained).
    """
    import rclpy

    rclpy.init()
    probe = _Probe()
    try:
        yield probe
    finally:
        probe.node.destroy_node()
        rclpy.try_shutdown()


def _latencies_ms(samples, commands) -> np.ndarray:
    """For each sample, the delay to the first command received after it and before the next sample, ms."""
    s = np.asarray(samples)
    c = np.asarray(commands)
    if s.size < 2 or c.size == 0:
        return np.array([])
    idx = np.searchsorted(c, s)
    ok = idx < c.size
    nxt = np.append(s[1:], np.inf)
    lat = np.where(ok, c[np.minimum(idx, c.size - 1)] - s, np.inf)
    lat = lat[ok & (lat < nxt - s)]
    return lat * 1e3


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--rate-hz", type=float, default=50.0, help="control rate of both runs, Hz")
    p.add_argument("--lockstep-sim-s", type=float, default=60.0,
                   help="simulated seconds of the lockstep run (0: none)")
    p.add_argument("--realtime-s", type=float, default=300.0, help="wall seconds of the real-time run")
    p.add_argument("--controller", default="fuzzy", help="traction controller: fuzzy, pi or off")
    p.add_argument("--estimator-rate-hz", type=float, default=None,
                   help="rate_hz of the posture and force estimators (default: the stack's)")
    p.add_argument("--contact-model", choices=("exact", "plane"), default=None,
                   help="the estimators' contact model (default: the stack's)")
    p.add_argument("--executors", default=None,
                   help="comma-separated ROVER_EXECUTOR values of the lockstep runs; the first is also the "
                        "real-time run's (default: the nodes' default executor, then single_threaded)")
    args = p.parse_args(argv)
    import rclpy

    from rover_msgs_py.node_runtime import EXECUTORS, default_discovery_range, executor_name

    if args.executors is None:
        first = executor_name()
        args.executors = [first] + [e for e in ("single_threaded",) if e != first]
    else:
        args.executors = [e.strip() for e in args.executors.split(",") if e.strip()]
        unknown = [e for e in args.executors if e not in EXECUTORS]
        if not args.executors or unknown:
            p.error(f"--executors: {', '.join(unknown) or 'none given'}; choose from {', '.join(EXECUTORS)}")
    from rover_nodes.stack import StackOptions

    default_discovery_range()                    # this process's probe and every node it starts
    estimators = {name: value for name, value in (("estimator_rate_hz", args.estimator_rate_hz),
                                                  ("contact_model", args.contact_model)) if value is not None}
    shown = StackOptions(**estimators)
    print(f"estimators: rate_hz {shown.estimator_rate_hz:g}, contact model {shown.contact_model}", flush=True)
    ok = True
    # 1. Lockstep, once per executor.
    rtfs = {}
    for executor in args.executors if args.lockstep_sim_s > 0 else ():
        with _probe_session() as probe:
            run_dir = Path(tempfile.mkdtemp(prefix=f"bench_lockstep_{executor}_"))
            opts = StackOptions(scenario="flat", controller=args.controller, lockstep=True,
                                control_rate_hz=args.rate_hz, time_limit_s=None, **estimators)
            procs = _start(opts, run_dir, {"on_finish": "reset"}, executor)
            try:
                if not probe.spin_until(lambda: probe.sim_time() > 1.0, 60):
                    print(f"bench_ros_loop: the lockstep stack did not start (logs in {run_dir})", file=sys.stderr)
                    return 1
                t0, s0 = time.perf_counter(), probe.sim_time()
                cpu0 = {name: _cpu_s(pr.pid) for name, pr in procs.items()}
                probe.spin_until(lambda: probe.sim_time() >= s0 + args.lockstep_sim_s, args.lockstep_sim_s * 10 + 60)
                t1, s1 = time.perf_counter(), probe.sim_time()
                cpu1 = {name: _cpu_s(pr.pid) for name, pr in procs.items()}
            finally:
                _stop(procs)
            rtf = rtfs[executor] = (s1 - s0) / (t1 - t0)
            print(f"lockstep, {args.rate_hz:g} Hz, every node its own process, {executor} executor: "
                  f"{s1 - s0:.1f} s simulated in {t1 - t0:.1f} s wall = {rtf:.1f}x real time  (target >= 10x: "
                  f"{'MET' if rtf >= 10 else 'MISSED'}, ratio {rtf / 10:.2f})", flush=True)
            print("  CPU in lockstep: " + ", ".join(f"{name} {100 * (cpu1[name] - cpu0[name]) / (t1 - t0):.0f} %"
                                                    for name in procs), flush=True)
    default = args.executors[0]
    if rtfs:
        ok &= rtfs[default] >= 10
        for executor in args.executors[1:]:
            print(f"  {default} / {executor}: {rtfs[default] / rtfs[executor]:.2f}x")

    # 2. Real time.
    with _probe_session() as probe:
        run_dir = Path(tempfile.mkdtemp(prefix="bench_realtime_"))
        opts = StackOptions(scenario="flat", controller=args.controller, lockstep=False, real_time_factor=1.0,
                            control_rate_hz=args.rate_hz, time_limit_s=None, **estimators)
        # Trials end at the goal (40 s on the flat course); the next one starts at once.
        probe.watch_loop()
        procs = _start(opts, run_dir, {"on_finish": "reset"}, default)
        try:
            if not probe.spin_until(lambda: probe.sim_time() > 1.0, 60):
                print(f"bench_ros_loop: the real-time stack did not start (logs in {run_dir})", file=sys.stderr)
                return 1
            start_sim = dict(probe.sim)
            cpu0 = {name: _cpu_s(pr.pid) for name, pr in procs.items()}
            probe.samples, probe.commands = [], []
            t0 = time.perf_counter()
            last = t0
            while time.perf_counter() - t0 < args.realtime_s:
                probe.spin_until(lambda: False, 1.0)
                if time.perf_counter() - last >= 30:
                    last = time.perf_counter()
                    print(f"  real time: {last - t0:5.0f} s of {args.realtime_s:.0f} s, sim t = "
                          f"{probe.sim_time():.1f} s, missed periods {probe.sim.get('missed_periods')}",
                          flush=True)
            wall = time.perf_counter() - t0
            cpu1 = {name: _cpu_s(pr.pid) for name, pr in procs.items()}
            end_sim = dict(probe.sim)
        finally:
            _stop(procs)
        missed = int(end_sim.get("missed_periods", "0")) - int(start_sim.get("missed_periods", "0"))
        late = int(end_sim.get("late_steps", "0")) - int(start_sim.get("late_steps", "0"))
        lat = _latencies_ms(probe.samples, probe.commands)
        print(f"real time x1, {args.rate_hz:g} Hz, {default} executor, {wall:.0f} s: {len(probe.samples)} samples, "
              f"{len(probe.commands)} commands, missed control periods {missed}, late steps {late}  (target 0 "
              f"missed: {'MET' if missed == 0 else 'MISSED'})")
        ok &= missed == 0
        if lat.size:
            print(f"  tachometer sample -> torque command latency: p50 {np.percentile(lat, 50):.2f} ms, "
                  f"p99 {np.percentile(lat, 99):.2f} ms, max {lat.max():.2f} ms ({lat.size} pairs)")
        for name in procs:
            used = cpu1[name] - cpu0[name]
            print(f"  CPU {name:20s} {100 * used / wall:5.1f} % of one core")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
