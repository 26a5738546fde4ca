"""Soak and flood benchmark of the stack over DDS: memory, file handles, missed periods, liveness; floods at 1 kHz.

Run from the repository root (after ``./scripts/setup.sh``)::

    . ros_ws/install/setup.bash
    ROS_DOMAIN_ID=43 .venv/bin/python bench/bench_soak_flood.py [--duration-s 1800] [--flood-s 30]

The stack's nodes (the command lines of ``rover_nodes stack``, via ``bench_ros_loop``'s helpers) run on the flat
course at 1x real time, trials restarting at the goal (``on_finish:=reset``, so ``/sim/reset`` code runs every
40 s).  After a warm-up (a tenth of ``--duration-s``, at least 10 s) each node's resident memory (``VmRSS``) and
open file descriptors are read; again at the end.  Targets (issue 13): memory after warm-up grows less than 10 %,
no missed control period, every node alive, no growth of file descriptors.

Then the flood: for ``--flood-s`` this process publishes ``/cmd_vel`` and ``/joint_states`` (valid, stamped with
the simulator's clock) at 1 kHz each, ten times their nominal rate.  Reported: the nodes' memory before and after,
the simulator's missed periods and late steps during the flood, the latency from each of the simulator's own
samples to the next torque command (p50, p99), and that every node is alive.  The queues are bounded by the
topic table's QoS (``/cmd_vel`` depth 1, ``/joint_states`` depth 10: older messages are dropped, not queued).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_ros_loop import _latencies_ms, _probe_session, _start, _stop  # noqa: E402


def _rss_kib(pid: int) -> float:
    """Resident memory of a process, KiB (nan if gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return float(line.split()[1])
    except OSError:
        pass
    return float("nan")


def _fds(pid: int) -> int:
    try:
        return len(list(Path(f"/proc/{pid}/fd").iterdir()))
    except OSError:
        return -1


def _snapshot(procs) -> dict[str, tuple[float, int]]:
    return {name: (_rss_kib(p.pid), _fds(p.pid)) for name, p in procs.items()}


#: ``header.frame_id`` of the flooded joint states (the simulator's are empty), to tell them apart.
FLOOD_FRAME = "flood"


def _watch_samples(probe, interface) -> None:
    """The simulator's samples and every torque command, with their arrival times (the latency)."""
    spec = interface.TOPICS
    probe.node.create_subscription(
        spec[interface.JOINT_STATES_TOPIC].msg_type, interface.JOINT_STATES_TOPIC,
        lambda m: m.header.frame_id != FLOOD_FRAME and probe.samples.append(time.perf_counter()),
        spec[interface.JOINT_STATES_TOPIC].qos)
    probe.node.create_subscription(spec[interface.WHEEL_EFFORT_COMMAND_TOPIC].msg_type,
                                   interface.WHEEL_EFFORT_COMMAND_TOPIC,
                                   lambda m: probe.commands.append(time.perf_counter()),
                                   spec[interface.WHEEL_EFFORT_COMMAND_TOPIC].qos)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--duration-s", type=float, default=1800.0, help="wall seconds of the soak at 1x real time")
    p.add_argument("--flood-s", type=float, default=30.0, help="wall seconds of the 1 kHz flood")
    p.add_argument("--flood-hz", type=float, default=1000.0, help="rate of each flooded topic, Hz")
    args = p.parse_args(argv)
    from rover_msgs_py import conversions, interface
    from rover_msgs_py.node_runtime import default_discovery_range
    from rover_nodes.stack import StackOptions

    default_discovery_range()
    ok = True
    with _probe_session() as probe:
        run_dir = Path(tempfile.mkdtemp(prefix="bench_soak_"))
        opts = StackOptions(scenario="flat", lockstep=False, real_time_factor=1.0, time_limit_s=None)
        _watch_samples(probe, interface)
        procs = _start(opts, run_dir, {"on_finish": "reset"})
        try:
            if not probe.spin_until(lambda: probe.sim_time() > 1.0, 60):
                print(f"bench_soak_flood: the stack did not start (logs in {run_dir})", file=sys.stderr)
                return 1
            warmup = max(10.0, args.duration_s / 10)
            probe.spin_until(lambda: False, warmup)
            before, sim0 = _snapshot(procs), dict(probe.sim)
            t0 = time.perf_counter()
            while time.perf_counter() - t0 < args.duration_s - warmup:
                probe.spin_until(lambda: False, 1.0)
            after, sim1 = _snapshot(procs), dict(probe.sim)
            alive = {n: pr.poll() is None for n, pr in procs.items()}
            missed = int(sim1.get("missed_periods", 0)) - int(sim0.get("missed_periods", 0))
            print(f"soak at 1x real time, {args.duration_s:.0f} s (warm-up {warmup:.0f} s), trials reset at the goal "
                  f"({int(sim1.get('resets', 0)) - int(sim0.get('resets', 0))} resets): missed control periods "
                  f"{missed} (target 0: {'MET' if missed == 0 else 'MISSED'})")
            for name in procs:
                growth = 100 * (after[name][0] - before[name][0]) / before[name][0]
                fd_growth = after[name][1] - before[name][1]
                met = growth < 10 and fd_growth <= 0 and alive[name]
                ok &= met
                print(f"  {name}: RSS {before[name][0] / 1024:.1f} -> {after[name][0] / 1024:.1f} MiB ({growth:+.1f} %, "
                      f"target < 10 %), fds {before[name][1]} -> {after[name][1]}, alive {alive[name]}  "
                      f"{'MET' if met else 'MISSED'}")
            ok &= missed == 0

            # The flood.
            node = probe.node
            joints_pub = node.create_publisher(interface.TOPICS[interface.JOINT_STATES_TOPIC].msg_type,
                                               interface.JOINT_STATES_TOPIC,
                                               interface.TOPICS[interface.JOINT_STATES_TOPIC].qos)
            cmd_pub = node.create_publisher(interface.TOPICS[interface.CMD_VEL_TOPIC].msg_type,
                                            interface.CMD_VEL_TOPIC, interface.TOPICS[interface.CMD_VEL_TOPIC].qos)
            before, sim0 = _snapshot(procs), dict(probe.sim)
            probe.samples, probe.commands = [], []
            period = 1.0 / args.flood_hz
            t0 = time.perf_counter()
            sent = 0
            while time.perf_counter() - t0 < args.flood_s:
                stamp = probe.sim_time()
                if np.isfinite(stamp):
                    msg = conversions.rover_joint_state(np.zeros(6), np.full(6, 0.5), np.zeros(6), np.zeros(4), stamp)
                    msg.header.frame_id = FLOOD_FRAME      # not the simulator's: left out of the latency
                    joints_pub.publish(msg)
                cmd_pub.publish(conversions.velocity_to_twist(0.025, 0.0))
                sent += 1
                probe.rclpy.spin_once(probe.node, timeout_sec=0.0)
                next_t = t0 + sent * period
                while time.perf_counter() < next_t:
                    probe.rclpy.spin_once(probe.node, timeout_sec=max(0.0, next_t - time.perf_counter()))
            wall = time.perf_counter() - t0
            probe.spin_until(lambda: False, 2.0)
            after, sim1 = _snapshot(procs), dict(probe.sim)
            alive = {n: pr.poll() is None for n, pr in procs.items()}
            missed = int(sim1.get("missed_periods", 0)) - int(sim0.get("missed_periods", 0))
            late = int(sim1.get("late_steps", 0)) - int(sim0.get("late_steps", 0))
            lat = _latencies_ms(probe.samples, probe.commands)
            q = (f"p50 {np.percentile(lat, 50):.2f} ms, p99 {np.percentile(lat, 99):.2f} ms" if lat.size
                 else "no latency measured")
            print(f"flood: /joint_states and /cmd_vel at {sent / wall:.0f} Hz each for {wall:.0f} s: missed periods "
                  f"{missed}, late steps {late}; sample-to-command latency {q}; every node alive "
                  f"{all(alive.values())}")
            for name in procs:
                print(f"  {name}: RSS {before[name][0] / 1024:.1f} -> {after[name][0] / 1024:.1f} MiB, fds "
                      f"{before[name][1]} -> {after[name][1]}")
            ok &= all(alive.values())
        finally:
            _stop(procs)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
