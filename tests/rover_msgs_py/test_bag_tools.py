"""The player's schedule, ``bag recover``, ``bag info`` and ``bag report`` on bags written here (no ROS graph).

The schedule is checked against hand-computed due times; recovery against the messages written before a writer
was abandoned as after SIGKILL; the report against a synthetic run whose forces, speeds, torques, distance,
energy (the lab rover's motor model) and controller switch are known.
"""

import functools
import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rover_msgs_py.bag_reader import open_bag
from rover_msgs_py.bag_recover import recover_bag
from rover_msgs_py.bag_schedule import PlaybackSchedule
from rover_msgs_py.bag_writer import BagWriter, WriterOptions
from rover_msgs_py.errors import BagError


@functools.lru_cache(maxsize=None)
def _store():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def _cdr(type_name, msg):
    return bytes(_store().serialize_cdr(msg, type_name))


def _t(name):
    return _store().types[name]


def _string(text):
    return _cdr("std_msgs/msg/String", _t("std_msgs/msg/String")(data=text))


# ------------------------------------------------------------------------------------------------- schedule
def test_schedule_is_absolute_with_rate_pause_and_jumps():
    s = PlaybackSchedule(bag_start_ns=10**9, wall_start_s=100.0, rate=2.0)
    assert s.due_s(10**9) == 100.0
    assert s.due_s(3 * 10**9) == 101.0                        # 2 bag s at rate 2
    assert s.bag_time_ns(100.5) == 2 * 10**9
    s.set_rate(1.0, 100.5)                                    # from bag 2 s on at rate 1
    assert s.due_s(3 * 10**9) == 101.5
    s.pause(101.0)
    assert s.paused and s.due_s(3 * 10**9) == math.inf and s.bag_time_ns(500.0) == int(2.5e9)
    s.resume(200.0)
    assert s.due_s(3 * 10**9) == 200.5
    s.jump(7 * 10**9, 300.0)
    assert s.bag_time_ns(301.0) == 8 * 10**9
    with pytest.raises(BagError, match="rate must be a number > 0"):
        s.set_rate(0.0, 1.0)


def test_schedule_does_not_drift():
    # Each due time comes from the anchor: a late wake-up shifts no later message.
    s = PlaybackSchedule(bag_start_ns=0, wall_start_s=0.0, rate=1.0)
    due = [s.due_s(k * 1_000_000) for k in range(1, 60_001)]     # one message a millisecond for 60 s
    assert_allclose(due, np.arange(1, 60_001) * 1e-3, rtol=0, atol=1e-9)


# ------------------------------------------------------------------------------------------------- recover
def _torn_bag(path, n_files=1, compression="none"):
    options = WriterOptions(max_bag_duration_s=1.0 if n_files > 1 else 0.0, compression_mode=compression,
                            compression_format="zstd" if compression != "none" else "", chunk_size_bytes=1000)
    writer = BagWriter(path, options)
    handle = writer.add_topic("/s", "std_msgs/msg/String")
    sent = []
    for i in range(100 * n_files):
        data = _string(f"m{i}")
        writer.write(handle, 10**9 + i * 10_000_000, data)
        sent.append(data)
    writer._file.close_chunk()              # the recorder's timer closes chunks; then the process dies
    writer.abort()
    return sent


@pytest.mark.parametrize("n_files, compression", [(1, "none"), (3, "none"), (3, "file"), (1, "message")])
def test_recover_keeps_every_whole_chunk(tmp_path, n_files, compression):
    sent = _torn_bag(tmp_path / "bag", n_files, compression)
    with pytest.raises(BagError, match="no metadata.yaml|does not list"):
        open_bag(tmp_path / "bag")
    result = recover_bag(tmp_path / "bag")
    assert result.kept == len(sent) and result.path == tmp_path / "bag_recovered"
    assert "recovered" in result.text() and str(len(sent)) in result.text()
    assert [f.complete for f in result.files][-1] is False
    with open_bag(result.path) as bag:
        assert [m.data for m in bag.messages()] == sent       # uncompressed, in order
        assert len(bag.file_names) == n_files
    assert (tmp_path / "bag").is_dir() and (tmp_path / "bag" / "metadata.yaml").exists() == (n_files > 1)


def test_recover_of_a_torn_chunk_keeps_the_whole_ones(tmp_path):
    sent = _torn_bag(tmp_path / "bag")
    path = tmp_path / "bag" / "bag_0.mcap"
    data = path.read_bytes()
    path.write_bytes(data[:len(data) * 6 // 10])
    result = recover_bag(tmp_path / "bag", tmp_path / "out")
    with open_bag(tmp_path / "out") as bag:
        kept = [m.data for m in bag.messages()]
    assert 0 < len(kept) < len(sent) and kept == sent[:len(kept)] and result.kept == len(kept)


def test_recover_refuses_to_overwrite(tmp_path):
    _torn_bag(tmp_path / "bag")
    (tmp_path / "bag_recovered").mkdir()
    with pytest.raises(BagError, match="exists already"):
        recover_bag(tmp_path / "bag")
    with pytest.raises(BagError, match="holds no MCAP"):
        recover_bag(tmp_path / "bag_recovered", tmp_path / "x")


# ------------------------------------------------------------------------------------------------- info
def test_info_prints_what_ros2_bag_info_prints(tmp_path):
    from rover_msgs_py.bag_info import format_size, info_text
    from rover_msgs_py.bag_qos import BagQos

    writer = BagWriter(tmp_path / "bag", WriterOptions(storage_preset_profile="zstd_fast"))
    handle = writer.add_topic("/terrain", "std_msgs/msg/String",
                              offered_qos_profiles=[BagQos(depth=1, durability="transient_local")])
    for i in range(3):
        writer.write(handle, 1_700_000_000_000_000_000 + i * 500_000_000, _string("x"))
    writer.close()
    with open_bag(tmp_path / "bag") as bag:
        text = info_text(bag)
    lines = text.splitlines()
    assert lines[0] == "Files:             bag_0.mcap"
    assert "Duration:          1.000000000s" in lines
    assert any(line.startswith("Start:             ") and line.endswith("(1700000000.000000000)") for line in lines)
    assert "Messages:          3" in lines and "Compression:       zstd (MCAP chunks)" in lines
    assert ("Topic information: Topic: /terrain | Type: std_msgs/msg/String | Count: 3 | "
            "Serialization Format: cdr") in lines
    assert "QoS:               /terrain: reliable transient_local keep_last 1" in lines
    assert (format_size(512), format_size(26_317), format_size(3 * 2**20)) == ("512 B", "25.7 KiB", "3.0 MiB")


# ------------------------------------------------------------------------------------------------- report
def _header(t):
    return _t("std_msgs/msg/Header")(stamp=_t("builtin_interfaces/msg/Time")(sec=int(t), nanosec=int(round(
        (t % 1) * 1e9))), frame_id="map")


def _status(name, **values):
    kv = _t("diagnostic_msgs/msg/KeyValue")
    return _t("diagnostic_msgs/msg/DiagnosticStatus")(level=0, name=name, message="", hardware_id="",
                                                     values=[kv(key=k, value=str(v)) for k, v in values.items()])


WHEELS = ("wheel_rear_right", "wheel_middle_right", "wheel_front_right", "wheel_rear_left", "wheel_middle_left",
          "wheel_front_left")
EFFORT_NM = np.array([0.1, 0.2, 0.3, 0.1, 0.2, 0.3])
COMMAND_NM = np.array([0.1, -0.2, 0.3, 0.35, 0.5, 0.6])


def _synthetic_run(path, speed_m_s=0.1, switch_at_s=1.0):
    """A 2 s run, 100 Hz: known forces, speeds, torques, pose; the controller switched fuzzy -> pi."""
    t_ = _t
    writer = BagWriter(path)
    h = {topic: writer.add_topic(topic, type_name) for topic, type_name in [
        ("/clock", "rosgraph_msgs/msg/Clock"), ("/joint_states", "sensor_msgs/msg/JointState"),
        ("/wheel_effort_controller/commands", "std_msgs/msg/Float64MultiArray"),
        ("/wheel_slip", "std_msgs/msg/Float64MultiArray"), ("/sim/ground_truth/pose", "geometry_msgs/msg/PoseStamped"),
        ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray"),
        ("/parameter_events", "rcl_interfaces/msg/ParameterEvent"),
        *[(f"/wheel_contacts/{w}", "geometry_msgs/msg/WrenchStamped") for w in WHEELS]]}
    layout = t_("std_msgs/msg/MultiArrayLayout")(dim=[], data_offset=0)
    log0 = 5 * 10**9                                        # log time = sim time + 5 s
    for k in range(201):
        sim = k * 0.01
        log = log0 + k * 10_000_000
        clock = t_("builtin_interfaces/msg/Time")(sec=int(sim), nanosec=int(round((sim % 1) * 1e9)))
        writer.write(h["/clock"], log, _cdr("rosgraph_msgs/msg/Clock", t_("rosgraph_msgs/msg/Clock")(clock=clock)))
        names = list(WHEELS) + ["rocker_right"]
        js = t_("sensor_msgs/msg/JointState")(header=_header(sim), name=names, position=np.zeros(7),
                                             velocity=np.append(np.full(6, 0.5 + 0.1 * np.arange(6)), np.nan),
                                             effort=np.append(EFFORT_NM, np.nan))
        writer.write(h["/joint_states"], log, _cdr("sensor_msgs/msg/JointState", js))
        cmd = t_("std_msgs/msg/Float64MultiArray")(layout=layout, data=COMMAND_NM)
        writer.write(h["/wheel_effort_controller/commands"], log + 1000,
                     _cdr("std_msgs/msg/Float64MultiArray", cmd))
        q = t_("geometry_msgs/msg/Quaternion")(x=0.0, y=0.0, z=math.sin(0.25), w=math.cos(0.25))   # yaw 0.5 rad
        pose = t_("geometry_msgs/msg/Pose")(position=t_("geometry_msgs/msg/Point")(
            x=1.0 + speed_m_s * sim * math.cos(0.5), y=2.0 + speed_m_s * sim * math.sin(0.5), z=0.0), orientation=q)
        writer.write(h["/sim/ground_truth/pose"], log, _cdr("geometry_msgs/msg/PoseStamped",
                                                            t_("geometry_msgs/msg/PoseStamped")(header=_header(sim),
                                                                                                pose=pose)))
        if k % 10 == 0:                                     # the estimator at 10 Hz
            vector = t_("geometry_msgs/msg/Vector3")
            for i, wheel in enumerate(WHEELS):
                wrench = t_("geometry_msgs/msg/WrenchStamped")(header=_header(sim), wrench=t_(
                    "geometry_msgs/msg/Wrench")(force=vector(x=1.0, y=0.0, z=10.0 + i + sim),
                                                torque=vector(x=0.0, y=0.0, z=0.0)))
                writer.write(h[f"/wheel_contacts/{wheel}"], log + 2000,
                             _cdr("geometry_msgs/msg/WrenchStamped", wrench))
            slip = t_("std_msgs/msg/Float64MultiArray")(layout=layout, data=np.full(6, sim / 4))
            writer.write(h["/wheel_slip"], log + 3000, _cdr("std_msgs/msg/Float64MultiArray", slip))
        if k % 50 == 0:                                     # statuses at 2 Hz
            controller = "fuzzy" if sim < switch_at_s else "pi"
            array = t_("diagnostic_msgs/msg/DiagnosticArray")(header=_header(sim), status=[
                _status("force_estimator: rover", stability_margin=0.8 - 0.1 * sim, power_w=1.0, energy_j=0.0),
                _status("traction_controller: traction controller", controller=controller, geometry="fsrl"),
                _status("sim: simulator", outcome="running" if k < 200 else "REACHED")])
            writer.write(h["/diagnostics"], log + 4000, _cdr("diagnostic_msgs/msg/DiagnosticArray", array))
        if abs(sim - switch_at_s) < 1e-9:
            value = t_("rcl_interfaces/msg/ParameterValue")(
                type=4, bool_value=False, integer_value=0, double_value=0.0, string_value="pi",
                byte_array_value=np.zeros(0, np.uint8), bool_array_value=np.zeros(0, bool),
                integer_array_value=np.zeros(0, np.int64), double_array_value=np.zeros(0), string_array_value=[])
            event = t_("rcl_interfaces/msg/ParameterEvent")(
                stamp=clock, node="/traction_controller", new_parameters=[],
                changed_parameters=[t_("rcl_interfaces/msg/Parameter")(name="controller", value=value)],
                deleted_parameters=[])
            writer.write(h["/parameter_events"], log + 5000, _cdr("rcl_interfaces/msg/ParameterEvent", event))
    writer.close()
    return path


@pytest.mark.ros          # the report reads the topic names of rover_msgs_py.interface (which imports rclpy)
def test_report_series_of_a_known_run(tmp_path):
    from rover_model.distribution import torque_saturation_ratio
    from rover_model.geometry import preset
    from rover_model.motor import FSRL_MOTORS, power_for_output_torques_w
    from rover_msgs_py.bag_report import load_run, run_summary

    run = load_run(_synthetic_run(tmp_path / "run"))
    assert_allclose(run.normal_force_n.t_s, np.arange(21) * 0.1, atol=1e-9)
    assert_allclose(run.normal_force_n.values, 10.0 + np.arange(6)[None, :] + run.normal_force_n.t_s[:, None])
    assert_allclose(run.slip_ratio.values[:, 0], run.slip_ratio.t_s / 4, atol=1e-3)     # clock-mapped time
    # Logged 1 us after the clock tick: mapped 1 us later (the last one, past the last tick, at that tick).
    assert_allclose(run.torque_command_nm.t_s[:-1], np.arange(200) * 0.01 + 1e-6, atol=1e-9)
    assert_allclose(run.torque_saturation.values[0], torque_saturation_ratio(COMMAND_NM,
                                                                             preset("fsrl").max_wheel_torque_nm))
    assert_allclose(run.wheel_speed_rad_s.values[5], 0.5 + 0.1 * np.arange(6))
    assert_allclose(run.distance_m.values[-1], 0.2, rtol=1e-9)                          # along the start heading
    power = float(np.sum(power_for_output_torques_w(FSRL_MOTORS, EFFORT_NM)))
    assert power > 0
    assert_allclose(run.energy_j.values[-1], power * 2.0, rtol=1e-9)
    assert_allclose(run.stability_margin.values, [0.8, 0.75, 0.7, 0.65, 0.6])
    assert run.switches == ((0.0, "fuzzy"), (1.0, "pi")) and run.outcome == "REACHED"
    summary = run_summary(run)
    assert summary["controllers"] == [{"t_s": 0.0, "controller": "fuzzy"}, {"t_s": 1.0, "controller": "pi"}]
    assert_allclose(summary["min_stability_margin"], 0.6)
    assert_allclose(summary["max_slip_ratio"], [0.5] * 6)
    assert_allclose(summary["normal_force_n"]["min"], 10.0 + np.arange(6))
    assert_allclose(summary["max_abs_torque_command_nm"], np.abs(COMMAND_NM))


@pytest.mark.ros
def test_report_of_two_runs_side_by_side(tmp_path):
    from rover_msgs_py.bag_report import PLOTS, write_report

    first = _synthetic_run(tmp_path / "fuzzy_run")
    second = _synthetic_run(tmp_path / "pi_run", speed_m_s=0.2, switch_at_s=0.5)
    report = write_report([first, second], tmp_path / "report")
    assert sorted(p.name for p in report.plots) == sorted(f"{name}.png" for name in PLOTS)
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in report.plots)
    summary = json.loads((tmp_path / "report" / "summary.json").read_text())
    assert [r["bag"] for r in summary["runs"]] == ["fuzzy_run", "pi_run"]
    assert_allclose(summary["second_minus_first"]["distance_m"], 0.2)
    assert summary["runs"][1]["controllers"][1] == {"t_s": 0.5, "controller": "pi"}
    assert "fuzzy_run: controller fuzzy -> pi, outcome REACHED, distance 0.200 m" in report.text()
    with pytest.raises(BagError, match="exists already"):
        write_report([first], tmp_path / "report")
    with pytest.raises(BagError, match="one bag, or two"):
        write_report([first, second, first], tmp_path / "other")
