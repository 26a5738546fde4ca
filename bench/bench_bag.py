"""Benchmark of ``bag record`` and ``bag play`` over DDS (figures, not a test).

Run from the repository root (after ``./scripts/setup.sh``)::

    ROS_DOMAIN_ID=42 .venv/bin/python bench/bench_bag.py [--record-s 60] [--rate-hz 5000] [--play-bag BAG]

Targets (issue): the recorder keeps up with 5,000 messages/s of ``/joint_states`` for 60 s with no loss; its
CPU and the bytes per message with and without compression; the player's schedule error at 1x and 10x.

1. Recording, once without compression and once with zstd chunks (``--storage-preset-profile zstd_fast``): a
   publisher process sends ``/joint_states`` messages as the simulator builds them (ten joints, the interface's
   QoS: reliable, keep last 10; and keep last 500, see ``--depths``), their bytes numbered, at ``--rate-hz`` on
   an absolute schedule for ``--record-s`` seconds, to ``bag record /joint_states`` (``python -m
   rover_nodes.bag_node``).  A reliable publisher keeping the last 10 messages gives a subscriber 2 ms at
   5 kHz to take each message before it is overwritten (the 100 ms it gives at the simulator's 100 Hz take 500).
   Reported: messages sent and recorded, lost and out of order (from the numbers), the rate the publisher reached, the
   recorder's CPU (user + system, from ``wait4``, less what its start-up took) per second of publishing and per
   message, and the bag's bytes per message.
2. Playing ``--play-bag`` (default the sample run ``bags/slope18_verge_fuzzy``, every topic) at rates 1 and 10: a
   subscriber process takes ``/joint_states`` raw and stamps each arrival; the schedule error of a message is its
   arrival minus its due time ``t0 + (t_log - t_first) / rate``, ``t0`` fitted as the median offset, so the
   constant DDS latency drops out.  Reported: median and 99th percentile of the absolute error, and the
   playback's duration against the bag's over the rate.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]

PUBLISHER = textwrap.dedent('''
    import struct, sys, time
    import numpy as np
    import rclpy
    from rclpy.serialization import serialize_message
    from rover_msgs_py import conversions as conv
    from rover_msgs_py.interface import JOINT_STATES_TOPIC, TOPICS

    rate_hz, duration_s, depth = float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
    rclpy.init()
    node = rclpy.create_node("bench_bag_publisher")
    spec = TOPICS[JOINT_STATES_TOPIC]
    qos = spec.qos
    qos.depth = depth
    pub = node.create_publisher(spec.msg_type, JOINT_STATES_TOPIC, qos)
    deadline = time.monotonic() + 30.0
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)
    template = conv.rover_joint_state(np.zeros(6), np.full(6, 0.5), np.full(6, 0.2), np.zeros(4),
                                      conv.stamp_from_seconds(0.0))
    n = int(rate_hz * duration_s)
    print("start", flush=True)
    start = time.monotonic()
    for i in range(n):
        template.position[0] = float(i)            # the message's number, read back from the bag
        template.header.stamp = conv.stamp_from_seconds(i / rate_hz)
        due = start + i / rate_hz
        while True:
            ahead = due - time.monotonic()
            if ahead <= 0:
                break
            if ahead > 0.002:
                time.sleep(ahead - 0.001)
        pub.publish(serialize_message(template))
    elapsed = time.monotonic() - start
    pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10.0))
    print(f"{n} {elapsed}", flush=True)
''')

LISTENER = textwrap.dedent('''
    import sys, time
    import rclpy
    from rclpy.qos import QoSProfile
    from rover_msgs_py.interface import JOINT_STATES_TOPIC, TOPICS

    out, quiet_s = sys.argv[1], float(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node("bench_bag_listener")
    arrivals = []
    node.create_subscription(TOPICS[JOINT_STATES_TOPIC].msg_type, JOINT_STATES_TOPIC,
                             lambda data: arrivals.append((time.monotonic(), data)), QoSProfile(depth=5000), raw=True)
    print("ready", flush=True)
    give_up = time.monotonic() + 120.0           # for the first message; then quiet_s after the last
    while (time.monotonic() - arrivals[-1][0] < quiet_s) if arrivals else (time.monotonic() < give_up):
        rclpy.spin_once(node, timeout_sec=0.05)
    from rclpy.serialization import deserialize_message
    msg_type = TOPICS[JOINT_STATES_TOPIC].msg_type
    with open(out, "w") as f:
        for t, data in arrivals:
            m = deserialize_message(data, msg_type)
            f.write(f"{t!r} {m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec}\\n")
''')


def _env() -> dict:
    from rover_msgs_py.node_runtime import default_discovery_range

    env = dict(os.environ)
    default_discovery_range(env)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO / p) for p in ("rover_model", "rover_traction", "rover_msgs_py",
                                                                   "rover_nodes")] + [env.get("PYTHONPATH", "")])
    return env


def _proc_cpu_s(pid: int) -> float:
    """User + system CPU time of a running process so far, s (``/proc/<pid>/stat``)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _wait_cpu_s(process: subprocess.Popen, timeout_s: float) -> float:
    """Wait for ``process``; its user + system CPU time, s (from wait4)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        pid, status, usage = os.wait4(process.pid, os.WNOHANG)
        if pid:
            process.returncode = os.waitstatus_to_exitcode(status)
            return usage.ru_utime + usage.ru_stime
        time.sleep(0.05)
    process.kill()
    _, _, usage = os.wait4(process.pid, 0)
    return usage.ru_utime + usage.ru_stime


def bench_record(folder: Path, rate_hz: float, duration_s: float, preset: str, depth: int) -> dict:
    from rover_msgs_py.bag_reader import open_bag
    from rover_msgs_py.bag_types import MessageDecoder

    bag = folder / f"record_{preset}_{depth}"
    env = _env()
    recorder = subprocess.Popen([sys.executable, "-m", "rover_nodes.bag_node", "record", "/joint_states", "-o",
                                 str(bag), "--storage-preset-profile", preset, "--progress-period", "0"],
                                env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    publisher = subprocess.Popen([sys.executable, "-c", PUBLISHER, str(rate_hz), str(duration_s), str(depth)], env=env,
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    started = publisher.stdout.readline().strip() == "start"
    cpu_before_s = _proc_cpu_s(recorder.pid)         # the recorder's start-up, left out of the figures
    out, err = publisher.communicate(timeout=duration_s * 3 + 120)
    if publisher.returncode != 0 or not started:
        recorder.kill()
        raise RuntimeError(f"publisher failed: {err[-2000:]}")
    sent, elapsed = out.split()
    sent, elapsed = int(sent), float(elapsed)
    time.sleep(1.0)
    recorder.send_signal(signal.SIGINT)
    cpu_s = _wait_cpu_s(recorder, 60.0) - cpu_before_s
    decoder = MessageDecoder()
    with open_bag(bag) as opened:
        numbers = [int(decoder.decode("sensor_msgs/msg/JointState", m.data).position[0]) for m in opened.messages()]
        size = opened.size_bytes
    numbers_array = np.array(numbers)
    return {"preset": preset, "publisher_depth": depth, "sent": sent, "recorded": len(numbers),
            "lost": sent - len(set(numbers)),
            "out_of_order": int(np.sum(np.diff(numbers_array) < 0)) if len(numbers) > 1 else 0,
            "publisher_rate_hz": sent / elapsed, "recorder_cpu_s": cpu_s,
            "recorder_cpu_percent": 100.0 * cpu_s / elapsed, "cpu_us_per_message": 1e6 * cpu_s / max(1, sent),
            "bytes_per_message": size / max(1, len(numbers)), "bag_bytes": size, "recorder_exit": recorder.returncode}


def bench_play(folder: Path, bag: Path, rate: float) -> dict:
    from rover_msgs_py.bag_reader import open_bag

    env = _env()
    arrivals_file = folder / f"arrivals_{rate:g}.txt"
    listener = subprocess.Popen([sys.executable, "-c", LISTENER, str(arrivals_file), "5.0"], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    listener.stdout.readline()
    with open_bag(bag) as opened:
        duration_s = opened.metadata.duration_ns * 1e-9
        recorded = {}
        for m in opened.messages(["/joint_states"]):
            recorded.setdefault(m.data, m.log_time_ns)
    player = subprocess.run([sys.executable, "-m", "rover_nodes.bag_node", "play", str(bag), "--rate", str(rate),
                             "--delay", "3"], env=env, capture_output=True, text=True,
                            timeout=duration_s / rate + 120)
    listener.wait(timeout=60)
    if player.returncode != 0 or listener.returncode != 0:
        raise RuntimeError(f"play failed: {player.stderr[-1500:]} {listener.stderr[-1500:]}")
    # Each arrival is matched to its recorded log time through the message's header stamp.
    from rover_msgs_py.bag_types import MessageDecoder
    decoder = MessageDecoder()
    log_of_stamp = {}
    for data, log in recorded.items():
        m = decoder.decode("sensor_msgs/msg/JointState", data)
        log_of_stamp[m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec] = log
    rows = [line.split() for line in arrivals_file.read_text().splitlines()]
    arrival = np.array([float(t) for t, _ in rows])
    log = np.array([log_of_stamp[int(s)] for _, s in rows], dtype=float) * 1e-9
    due = (log - log[0]) / rate
    offset = np.median(arrival - due)
    error = np.abs(arrival - due - offset)
    return {"rate": rate, "messages": len(rows), "of": len(recorded),
            "median_error_ms": 1e3 * float(np.median(error)), "p99_error_ms": 1e3 * float(np.percentile(error, 99)),
            "played_s": float(arrival[-1] - arrival[0]), "expected_s": float(due[-1])}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--record-s", type=float, default=60.0, help="seconds of each recording")
    p.add_argument("--rate-hz", type=float, default=5000.0, help="/joint_states messages a second")
    p.add_argument("--depths", type=int, nargs="+", default=[10, 500],
                   help="history depths of the publisher (10: the interface's QoS of /joint_states)")
    p.add_argument("--play-bag", type=Path, default=REPO / "bags" / "slope18_verge_fuzzy", help="bag to play")
    p.add_argument("--rates", type=float, nargs="+", default=[1.0, 10.0], help="playback rates")
    p.add_argument("--json", type=Path, default=None, help="also write the figures as JSON here")
    args = p.parse_args(argv)
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    results = {"record": [], "play": []}
    with tempfile.TemporaryDirectory(prefix="bench_bag_") as tmp:
        folder = Path(tmp)
        for depth in args.depths:
            for preset in ("none", "zstd_fast"):
                r = bench_record(folder, args.rate_hz, args.record_s, preset, depth)
                results["record"].append(r)
                shutil.rmtree(folder / f"record_{preset}_{depth}")
                print(f"record {args.rate_hz:.0f} msg/s for {args.record_s:.0f} s, publisher keep last {depth}, "
                      f"chunks {preset}: sent {r['sent']}, recorded {r['recorded']}, lost {r['lost']}, out of order "
                      f"{r['out_of_order']} (publisher {r['publisher_rate_hz']:.0f} msg/s); recorder CPU "
                      f"{r['recorder_cpu_percent']:.0f} % of a core, {r['cpu_us_per_message']:.1f} us/message; "
                      f"{r['bytes_per_message']:.1f} bytes/message ({r['bag_bytes'] / 2**20:.1f} MiB)", flush=True)
        for rate in args.rates:
            r = bench_play(folder, args.play_bag, rate)
            results["play"].append(r)
            print(f"play {args.play_bag.name} at {rate:g}x: {r['messages']} of {r['of']} /joint_states received; "
                  f"schedule error median {r['median_error_ms']:.3f} ms, p99 {r['p99_error_ms']:.3f} ms; played "
                  f"{r['played_s']:.3f} s for {r['expected_s']:.3f} s "
                  f"({100 * (r['played_s'] / r['expected_s'] - 1):+.3f} %)", flush=True)
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
