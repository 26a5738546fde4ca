"""``bag record`` / ``bag play`` as real processes over DDS, and the bag command line's answers to bad input.

The recorder and player are the colcon-installed ``bag`` executable (``ros2 run rover_nodes bag``); the rest of
the graph is the test's own rclpy node, which publishes what is recorded and subscribes raw to what is played,
so bytes are compared as they go over the wire (the test publishes the CDR bytes of ``serialize_message``,
which DDS pads with zeros to a multiple of 4).  Recorded bags are also read by the independent reader
(Foxglove's TypeScript libraries, ``tests/foxglove_reader.py``).  Every wait is bounded.
"""

import signal
import subprocess
import time
from collections import defaultdict

import numpy as np
import pytest
from bag_fixtures import FIXTURE_NAMES, fixture_messages, make_fixture_bag
from foxglove_reader import foxglove_read
from ros_helpers import GraphClient, ros_modules, stop

pytestmark = pytest.mark.ros

START_TIMEOUT_S = 20.0      # interpreter start, rclpy init, discovery
EXIT_TIMEOUT_S = 20.0


def _wire(data):
    """CDR bytes as a subscriber receives them over DDS: padded with zeros to a multiple of 4."""
    return data + bytes(-len(data) % 4)


def _publish(publisher, serialize, msg):
    """Publish ``msg`` as its CDR bytes; the bytes as they arrive over DDS (padded with zeros to 4 bytes).

    Published as bytes because the padding *inside* a message (after a ``uint8`` before a ``uint32``) is whatever
    the serialiser left there: two serialisations of one message may differ in it.
    """
    data = serialize(msg)
    publisher.publish(data)
    return _wire(data)


@pytest.fixture
def ros():
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu, JointState, PointCloud2
    from std_msgs.msg import Float64MultiArray, String

    return ros_modules(serialize=serialize_message, JointState=JointState, Imu=Imu, PointCloud2=PointCloud2,
                       Float64MultiArray=Float64MultiArray, String=String)


@pytest.fixture
def run_bag(installed):
    """``run_bag(*args) -> Popen`` of the installed ``bag`` executable (stderr alone in ``process.stderr_text()``)."""
    def run(*args):
        process = installed.run("rover_nodes", "bag", *args)
        err = installed.workdir / f"bag{len(installed.processes) - 1}.err"
        process.stderr_text = lambda: err.read_text(errors="replace")
        process.workdir = installed.workdir
        return process
    return run


class Graph(GraphClient):
    """The test's node: publishers of interface topics, raw subscriptions that keep (receive time, bytes)."""

    def __init__(self, domain_id):
        super().__init__(domain_id, "bag_test", spin_period_s=0.005)
        self.received = defaultdict(list)
        self.subscriptions = {}

    def publisher(self, topic, qos=None, msg_type=None):
        from rover_msgs_py.interface import TOPICS

        spec = TOPICS.get(topic)
        return self.node.create_publisher(msg_type or spec.msg_type, topic, qos or spec.qos)

    def listen(self, topic, msg_type, qos, key=None):
        """Subscribe raw to ``topic``; messages go to ``self.received[key or topic]``."""
        key = key or topic
        self.subscriptions[key] = self.node.create_subscription(
            msg_type, topic, lambda data, k=key: self.received[k].append((time.monotonic(), data)), qos, raw=True)

    def wait_matched(self, entities, timeout_s, process=None):
        """Spin until every publisher has a subscriber / every subscription a publisher."""
        def matched():
            return all((e.get_subscription_count() if hasattr(e, "get_subscription_count")
                        else e.get_publisher_count()) > 0 for e in entities)
        assert self.spin_until(matched, timeout_s, process), (
            "endpoints did not match" + (f":\n{process.log()}" if process is not None else ""))

    def call_empty(self, service):
        from std_srvs.srv import Empty
        return self.call(self.node.create_client(Empty, service), Empty.Request())

    def call_trigger(self, service):
        from std_srvs.srv import Trigger
        return self.call(self.node.create_client(Trigger, service), Trigger.Request())


@pytest.fixture
def graph(graph_client):
    return graph_client(Graph)


def _wait_exit(process, timeout_s=EXIT_TIMEOUT_S):
    try:
        return process.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        pytest.fail(f"bag did not exit within {timeout_s} s:\n{process.log()}")


def _terrain(ros):
    from rover_model.terrain import slope
    return ros.conv.terrain_to_pointcloud(slope(0.17, length_m=0.5, width_m=0.3, spacing_m=0.05),
                                          ros.conv.stamp_from_seconds(0.0))


def _play_into(graph, run_bag, bag, subscriptions, *args, timeout_s=60.0):
    """Play ``bag`` paused, subscribe raw to ``subscriptions`` {topic: (type, qos)}, resume, wait for the end."""
    for topic, (msg_type, qos) in subscriptions.items():
        graph.listen(topic, msg_type, qos)
    player = run_bag("play", str(bag), "--start-paused", *args)
    graph.wait_matched(list(graph.subscriptions.values()), START_TIMEOUT_S, player)
    assert graph.call_trigger("/rosbag2_player/is_paused").success
    graph.call_empty("/rosbag2_player/resume")
    assert graph.spin_until(lambda: player.poll() is not None, timeout_s), f"player did not finish:\n{player.log()}"
    graph.spin_for(0.3)
    assert player.returncode == 0, player.log()
    assert "Traceback" not in player.log()
    return player


# ------------------------------------------------------------------------------------------------- round trip
RECORD_VARIANTS = {
    "plain": [],
    "split_by_duration_zstd_chunks": ["-d", "1", "--storage-preset-profile", "zstd_fast"],
    "split_by_size_file_compression": ["-b", "30000", "--compression-mode", "file", "--compression-format", "zstd"],
    "message_compression": ["--compression-mode", "message", "--compression-format", "zstd"],
}


@pytest.mark.parametrize("variant", list(RECORD_VARIANTS))
def test_published_is_recorded_is_replayed(ros, graph, run_bag, tmp_path, variant):
    from rover_msgs_py.bag_reader import open_bag
    from rover_msgs_py.interface import TERRAIN_QOS, TOPICS

    iface = ros.iface
    terrain_pub = graph.publisher(iface.TERRAIN_TOPIC)
    terrain = _terrain(ros)
    sent = {iface.TERRAIN_TOPIC: [_publish(terrain_pub, ros.serialize, terrain)]}   # latched before recording
    pubs = {t: graph.publisher(t) for t in (iface.JOINT_STATES_TOPIC, iface.IMU_TOPIC, iface.WHEEL_SLIP_TOPIC)}
    bag = tmp_path / "bag"
    recorder = run_bag("record", "-o", str(bag), "--polling-interval", "50", "--progress-period", "0",
                       *RECORD_VARIANTS[variant])
    graph.wait_matched([terrain_pub, *pubs.values()], START_TIMEOUT_S, recorder)
    graph.spin_for(0.3)
    sent |= {t: [] for t in pubs}
    for i in range(200):
        js = ros.conv.rover_joint_state(np.full(6, 0.01 * i), np.full(6, 0.5), np.zeros(6), np.zeros(4),
                                        ros.conv.stamp_from_seconds(0.01 * i))
        messages = {iface.JOINT_STATES_TOPIC: js, iface.IMU_TOPIC: ros.Imu(header=js.header)}
        if i % 4 == 0:
            messages[iface.WHEEL_SLIP_TOPIC] = ros.conv.slip_to_message(np.full(6, i / 200))
        for topic, msg in messages.items():
            sent[topic].append(_publish(pubs[topic], ros.serialize, msg))
        graph.spin_for(0.01)
    graph.spin_for(0.5)
    stop(recorder, signal.SIGINT, EXIT_TIMEOUT_S)

    with open_bag(bag) as opened:
        meta = opened.metadata
        recorded = defaultdict(list)
        stamps = []
        for message in opened.messages():
            recorded[message.topic].append(message.data)
            stamps.append(message.log_time_ns)
        files = opened.file_names
    # Counts and bytes: reliable topics exactly; the best-effort IMU as a subsequence, nearly all of it.
    for topic in (iface.TERRAIN_TOPIC, iface.JOINT_STATES_TOPIC, iface.WHEEL_SLIP_TOPIC):
        assert recorded[topic] == sent[topic], topic
        assert meta.topic(topic).message_count == len(sent[topic])
    imu = recorded[iface.IMU_TOPIC]
    assert len(imu) >= 190 and imu == [m for m in sent[iface.IMU_TOPIC] if m in set(imu)]
    assert stamps == sorted(stamps)
    # QoS as the publishers offered it.
    for topic in (iface.TERRAIN_TOPIC, iface.JOINT_STATES_TOPIC, iface.IMU_TOPIC, iface.WHEEL_SLIP_TOPIC):
        (offered,) = meta.topic(topic).offered_qos_profiles
        qos = TOPICS[topic].qos
        assert offered.reliability == qos.reliability.name.lower(), topic
        assert offered.durability == qos.durability.name.lower(), topic
        assert meta.topic(topic).type == TOPICS[topic].type_name
        assert meta.topic(topic).type_description_hash.startswith("RIHS01_")
    if variant != "plain" and variant != "message_compression":
        assert len(files) >= 2, files
    assert all(f.endswith(".zstd") for f in files) == (variant == "split_by_size_file_compression")

    # A reader that is not ours reads and decodes every message.
    fox = foxglove_read(bag, all_messages=[iface.JOINT_STATES_TOPIC])
    assert fox["missing_fields"] == []
    assert {t: v["count"] for t, v in fox["topics"].items()} == {t.name: t.message_count for t in meta.topics}
    assert all(v["ordered"] and v["schema_encoding"] == "ros2msg" and v["message_encoding"] == "cdr"
               and v["trailing_bytes"] < 8 for v in fox["topics"].values())
    decoded = fox["topics"][iface.JOINT_STATES_TOPIC]["messages"]
    assert [m["position"][:6] for m in decoded] == [[0.01 * i] * 6 for i in range(200)]
    assert decoded[7]["header"]["stamp"] == {"sec": 0, "nanosec": 70_000_000}
    assert fox["topics"][iface.TERRAIN_TOPIC]["first"]["height"] == terrain.height

    # Replayed: the same bytes in the same order, with the recorded QoS; the map latched.
    for publisher in (terrain_pub, *pubs.values()):      # the player alone publishes now
        graph.node.destroy_publisher(publisher)
    subscriptions = {t: (TOPICS[t].msg_type, TOPICS[t].qos) for t in sent}
    player = _play_into(graph, run_bag, bag, subscriptions)
    for topic in (iface.TERRAIN_TOPIC, iface.JOINT_STATES_TOPIC, iface.WHEEL_SLIP_TOPIC):
        assert [d for _, d in graph.received[topic]] == recorded[topic], topic
    assert len(graph.received[iface.IMU_TOPIC]) >= 0.95 * len(imu)
    assert f"published {meta.message_count} messages" in player.log()


def test_latched_topic_replays_latched(ros, graph, run_bag, tmp_path):
    from rover_msgs_py.bag_qos import BagQos
    from rover_msgs_py.bag_writer import BagWriter
    from rover_msgs_py.interface import TERRAIN_QOS, TERRAIN_TOPIC

    writer = BagWriter(tmp_path / "bag")
    handle = writer.add_topic(TERRAIN_TOPIC, "sensor_msgs/msg/PointCloud2",
                              offered_qos_profiles=[BagQos(history="unknown", depth=0, durability="transient_local")])
    tick = writer.add_topic("/tick", "std_msgs/msg/String")
    data = ros.serialize(_terrain(ros))
    writer.write(handle, 10**9, data)
    for i in range(30):                                   # 3 s of playback after the map
        writer.write(tick, 10**9 + (i + 1) * 100_000_000, ros.serialize(ros.String(data=str(i))))
    writer.close()
    player = run_bag("play", str(tmp_path / "bag"))
    # Subscribe only once the map has gone out: a volatile replay would never deliver it.
    assert graph.spin_until(lambda: "playing" in player.log(), START_TIMEOUT_S, player), player.log()
    graph.spin_for(1.5)
    graph.listen(TERRAIN_TOPIC, ros.PointCloud2, TERRAIN_QOS)
    assert graph.spin_until(lambda: graph.received[TERRAIN_TOPIC], 10.0, player), player.log()
    assert graph.received[TERRAIN_TOPIC][0][1] == _wire(data)
    (info,) = graph.node.get_publishers_info_by_topic(TERRAIN_TOPIC)
    assert info.qos_profile.durability.name == "TRANSIENT_LOCAL"
    assert _wait_exit(player) == 0


def test_discovery_filters_and_sim_time_stamps(ros, graph, run_bag, tmp_path):
    from rosgraph_msgs.msg import Clock

    from rover_msgs_py.bag_reader import open_bag
    from rover_msgs_py.interface import CLOCK_QOS, TERRAIN_TOPIC

    terrain_pub = graph.publisher(TERRAIN_TOPIC)
    terrain_pub.publish(_terrain(ros))
    clock_pub = graph.publisher("/clock", CLOCK_QOS, Clock)
    imu_pub = graph.publisher(ros.iface.IMU_TOPIC)
    bag = tmp_path / "bag"
    recorder = run_bag("record", "--all", "--exclude-regex", "^/imu$|^/rosout$", "--use-sim-time", "-o",
                       str(bag), "--polling-interval", "50", "--progress-period", "0")
    graph.wait_matched([terrain_pub, clock_pub], START_TIMEOUT_S, recorder)
    graph.spin_for(0.5)

    def tick(seconds):
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = int(seconds), int(round((seconds % 1) * 1e9))
        clock_pub.publish(msg)
        imu_pub.publish(ros.Imu())

    for k in range(20):                                   # sim time 100.00 .. 100.19 s
        tick(100.0 + 0.01 * k)
        graph.spin_for(0.01)
    late = graph.publisher("/late/topic", ros.iface.RELIABLE_QOS, ros.String)   # appears while recording
    graph.wait_matched([late], START_TIMEOUT_S, recorder)
    for k in range(20, 40):
        tick(100.0 + 0.01 * k)
        late.publish(ros.String(data=str(k)))
        graph.spin_for(0.01)
    graph.spin_for(0.5)
    stop(recorder, signal.SIGINT, EXIT_TIMEOUT_S)
    with open_bag(bag) as opened:
        topics = {t.name: t.message_count for t in opened.topics}
        assert topics["/late/topic"] == 20 and topics[TERRAIN_TOPIC] == 1 and topics["/clock"] >= 35
        assert "/imu" not in topics and "/rosout" not in topics and "/parameter_events" in topics
        messages = list(opened.messages())
    stamps = np.array([m.log_time_ns for m in messages]) * 1e-9
    assert np.all((stamps >= 100.0 - 1e-9) & (stamps <= 100.4)), stamps      # sim time, not wall time
    terrain_stamp = next(m.log_time_ns for m in messages if m.topic == TERRAIN_TOPIC)
    assert terrain_stamp == messages[0].log_time_ns   # latched before the first /clock: written at its time


# ------------------------------------------------------------------------------------------------- the player
def test_player_controls_and_clock(ros, graph, run_bag, tmp_path):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from rosgraph_msgs.msg import Clock

    from rover_msgs_py.bag_writer import BagWriter
    from rover_msgs_py.interface import CLOCK_QOS

    writer = BagWriter(tmp_path / "bag")
    handle = writer.add_topic("/tick", "std_msgs/msg/String")
    recorded_clock = writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    start_ns = 50 * 10**9
    for i in range(40):                                   # one message each 0.1 s: 4 s at rate 1
        writer.write(handle, start_ns + i * 100_000_000, ros.serialize(ros.String(data=str(i))))
        writer.write(recorded_clock, start_ns + i * 100_000_000, ros.serialize(Clock()))
    writer.close()
    graph.listen("/tick", ros.String, 10)
    clocks = []
    graph.node.create_subscription(Clock, "/clock", clocks.append, CLOCK_QOS)
    player = run_bag("play", str(tmp_path / "bag"), "--start-paused", "--clock", "50")
    graph.wait_matched([graph.subscriptions["/tick"]], START_TIMEOUT_S, player)
    assert graph.call_trigger("/rosbag2_player/is_paused").success
    assert graph.call_trigger("/rosbag2_player/play_next").success
    graph.spin_for(0.5)
    assert [d for _, d in graph.received["/tick"]] == [_wire(ros.serialize(ros.String(data="0")))]  # one, still paused
    set_rate = graph.node.create_client(SetParameters, "/rosbag2_player/set_parameters")
    request = SetParameters.Request(parameters=[Parameter(name="rate", value=ParameterValue(
        type=ParameterType.PARAMETER_DOUBLE, double_value=4.0))])
    assert graph.call(set_rate, request).results[0].successful
    request.parameters[0].value.double_value = -1.0
    assert not graph.call(set_rate, request).results[0].successful    # refused: the range is (0, 1000]
    started = time.monotonic()
    graph.call_empty("/rosbag2_player/toggle_paused")
    assert not graph.call_trigger("/rosbag2_player/is_paused").success
    assert graph.spin_until(lambda: player.poll() is not None, 20.0), player.log()
    elapsed = time.monotonic() - started
    received = graph.received["/tick"]
    assert [d for _, d in received] == [_wire(ros.serialize(ros.String(data=str(i)))) for i in range(40)]
    span = received[-1][0] - received[1][0]
    assert 3.8 / 4 * 0.9 < span < 3.8 / 4 * 1.2, span     # 38 intervals of 0.1 s at rate 4
    assert elapsed < 4.0
    assert player.returncode == 0, player.log()
    stamps = [c.clock.sec + c.clock.nanosec * 1e-9 for c in clocks]
    assert stamps and all(50.0 <= s <= 54.0 for s in stamps), stamps[:5]
    assert stamps == sorted(stamps) and max(stamps) > 51.0   # bag time, not the recorded (zero) clock


@pytest.mark.parametrize("name", FIXTURE_NAMES)
def test_bags_of_metadata_versions_4_to_8_play(ros, graph, run_bag, tmp_path, name):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from sensor_msgs.msg import Imu
    from std_msgs.msg import Float64MultiArray, String

    from rover_msgs_py.interface import TERRAIN_QOS

    bag = make_fixture_bag(name, tmp_path / name)
    best_effort = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)
    _play_into(graph, run_bag, bag, {"/fixture/latched": (String, TERRAIN_QOS),
                                      "/fixture/numbers": (Float64MultiArray, 50),
                                      "/fixture/imu": (Imu, best_effort)})
    expected = defaultdict(list)
    for topic, _, data in fixture_messages():
        expected[topic].append(_wire(data))
    for topic in ("/fixture/latched", "/fixture/numbers"):
        assert [d for _, d in graph.received[topic]] == expected[topic], topic
    assert len(graph.received["/fixture/imu"]) >= 18


# ------------------------------------------------------------------------------------------------- crash safety
def test_sigkill_loses_at_most_about_a_second_and_recover_gives_a_valid_bag(ros, graph, run_bag, tmp_path):
    from rover_msgs_py.bag_reader import open_bag
    from rover_msgs_py.bag_recover import recover_bag
    from rover_msgs_py.bag_storage import salvage_mcap

    pub = graph.publisher(ros.iface.JOINT_STATES_TOPIC)
    bag = tmp_path / "bag"
    recorder = run_bag("record", "-o", str(bag), "--polling-interval", "50", "--progress-period", "0")
    graph.wait_matched([pub], START_TIMEOUT_S, recorder)
    graph.spin_for(0.3)
    sent = []
    started = time.monotonic()
    killed_at = None
    i = 0
    while time.monotonic() - started < 4.0:
        if killed_at is None and time.monotonic() - started >= 3.0:
            recorder.send_signal(signal.SIGKILL)
            killed_at = len(sent)
        msg = ros.conv.rover_joint_state(np.full(6, float(i)), np.zeros(6), np.zeros(6), np.zeros(4),
                                         ros.conv.stamp_from_seconds(float(i)))
        sent.append(_publish(pub, ros.serialize, msg))
        i += 1
        graph.spin_for(0.01)                              # about 100 messages a second
    assert _wait_exit(recorder) == -signal.SIGKILL
    rate_hz = killed_at / 3.0
    (file,) = [p for p in bag.iterdir() if p.suffix == ".mcap"]
    salvaged = salvage_mcap(file)
    kept = [data for _, _, data in salvaged.messages]
    assert kept == sent[:len(kept)]                      # a prefix, in order, byte for byte
    lost_s = (killed_at - len(kept)) / rate_hz
    assert lost_s <= 1.0, f"lost {killed_at - len(kept)} messages, {lost_s:.2f} s"

    recovered = recover_bag(bag)
    assert recovered.kept == len(kept) and recovered.path == tmp_path / "bag_recovered"
    with open_bag(recovered.path) as opened:
        assert [m.data for m in opened.messages()] == kept
    fox = foxglove_read(recovered.path)
    assert fox["missing_fields"] == [] and fox["topics"][ros.iface.JOINT_STATES_TOPIC]["count"] == len(kept)


# ------------------------------------------------------------------------------------------------- bad input
def _one_line_error(process, *phrases):
    code = _wait_exit(process)
    err = process.stderr_text().strip()
    assert code == 1, f"exit {code}:\n{process.log()}"
    assert "Traceback" not in process.log(), process.log()
    assert len(err.splitlines()) == 1, err
    for phrase in phrases:
        assert phrase in err, err
    return err


def _snapshot(folder):
    return {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def test_play_and_record_refuse_bad_input(ros, run_bag, tmp_path):
    from rover_msgs_py.bag_writer import BagWriter

    data = tmp_path / "data"                              # the processes write their output in tmp_path
    # An unknown message type: the bag holds its definition, but its package is not installed.
    writer = BagWriter(data / "unknown")
    writer.add_topic("/x", "no_such_msgs/msg/Thing", definition="int32 value\n")
    writer.close()
    # A truncated file.
    writer = BagWriter(data / "torn")
    handle = writer.add_topic("/s", "std_msgs/msg/String")
    for i in range(100):
        writer.write(handle, 10**9 + i, ros.serialize(ros.String(data=str(i))))
    writer.close()
    torn = (data / "torn" / "torn_0.mcap").read_bytes()
    (data / "torn" / "torn_0.mcap").write_bytes(torn[:-100])
    before = _snapshot(data)
    cases = [
        (run_bag("play", str(data / "missing")), ["does not exist"]),
        (run_bag("play", str(data / "unknown")), ["unknown message type no_such_msgs/msg/Thing"]),
        (run_bag("play", str(data / "torn")), ["no MCAP summary", "bag recover"]),
        (run_bag("record", "-o", str(data / "torn"), "--progress-period", "0"), ["exists already"]),
    ]
    for process, phrases in cases:
        _one_line_error(process, *phrases)
    assert _snapshot(data) == before


@pytest.mark.parametrize("make, argv, phrase", [
    (None, ["info", "{tmp}/missing"], "does not exist"),
    (None, ["recover", "{tmp}/missing"], "does not exist"),
    ("good", ["recover", "{tmp}/bag", "-o", "{tmp}/bag"], "exists already"),
    ("count", ["info", "{tmp}/bag"], "the files hold 5"),
    ("garbage", ["info", "{tmp}/bag"], "not a readable MCAP file"),
    ("torn", ["info", "{tmp}/bag"], "no MCAP summary"),
    ("good", ["report", "{tmp}/bag", "-o", "{tmp}/bag"], "exists already"),
])
def test_offline_subcommands_refuse_bad_input(ros, tmp_path, capsys, make, argv, phrase):
    import yaml

    from rover_msgs_py.bag_writer import BagWriter
    from rover_nodes.bag_node import main

    if make is not None:
        writer = BagWriter(tmp_path / "bag")
        handle = writer.add_topic("/s", "std_msgs/msg/String")
        for i in range(5):
            writer.write(handle, 10**9 + i, ros.serialize(ros.String(data=str(i))))
        writer.close()
        path = tmp_path / "bag"
        if make == "count":
            tree = yaml.safe_load((path / "metadata.yaml").read_text())
            tree["rosbag2_bagfile_information"]["topics_with_message_count"][0]["message_count"] = 6
            (path / "metadata.yaml").write_text(yaml.safe_dump(tree))
        elif make == "garbage":
            (path / "bag_0.mcap").write_bytes(b"\x89MCAP0\r\n" + bytes(200) + b"\x89MCAP0\r\n")
        elif make == "torn":
            (path / "bag_0.mcap").write_bytes((path / "bag_0.mcap").read_bytes()[:-40])
    before = _snapshot(tmp_path)
    code = main([a.format(tmp=tmp_path) for a in argv])
    out, err = capsys.readouterr()
    assert code == 1 and len(err.strip().splitlines()) == 1 and phrase in err, (code, out, err)
    assert err.startswith(f"bag {argv[0]}: ")
    assert _snapshot(tmp_path) == before


def test_every_subcommand_has_help(ros, capsys):
    from rover_nodes.bag_node import main

    for command, options in {"record": ["--all", "--exclude-regex", "--max-bag-size", "--max-bag-duration",
                                        "--storage-preset-profile", "--compression-mode", "--use-sim-time"],
                             "play": ["--rate", "--loop", "--topics", "--exclude-topics", "--start-offset",
                                      "--start-paused", "--clock", "--remap"],
                             "info": ["bag"], "recover": ["--output"], "report": ["--output"]}.items():
        with pytest.raises(SystemExit) as done:
            main([command, "--help"])
        assert done.value.code == 0
        text = capsys.readouterr().out
        assert all(option in text for option in options), (command, text)


# ------------------------------------------------------------------------------------------------- timing
TIMING_BAG_S = 60.0


@pytest.mark.slow
@pytest.mark.parametrize("rate", [1.0, 2.0])
def test_playback_keeps_recorded_intervals_over_a_60_s_bag(ros, graph, run_bag, tmp_path, rate):
    from rclpy.qos import QoSProfile

    from rover_msgs_py.bag_writer import BagWriter

    rng = np.random.default_rng(12)
    stamps = np.cumsum(rng.integers(5_000_000, 40_000_000, size=4000))        # irregular, 5 to 40 ms apart
    stamps = 10**18 + stamps[stamps <= TIMING_BAG_S * 1e9]
    writer = BagWriter(tmp_path / "bag")
    handle = writer.add_topic("/tick", "std_msgs/msg/String")
    for i, stamp in enumerate(stamps):
        writer.write(handle, int(stamp), ros.serialize(ros.String(data=str(i))))
    writer.close()
    _play_into(graph, run_bag, tmp_path / "bag", {"/tick": (ros.String, QoSProfile(depth=1000))},
               "--rate", str(rate), timeout_s=TIMING_BAG_S / rate + 30.0)
    received = np.array([t for t, _ in graph.received["/tick"]])
    assert len(received) == len(stamps)
    expected = np.diff(stamps) * 1e-9 / rate
    error = np.abs(np.diff(received) - expected)
    assert np.median(error) < 0.002, f"median interval error {np.median(error) * 1e3:.2f} ms"
    span, expected_span = received[-1] - received[0], (stamps[-1] - stamps[0]) * 1e-9 / rate
    assert abs(span - expected_span) / expected_span < 0.005, (span, expected_span)
    print(f"rate {rate:g}: {len(received)} messages over {span:.3f} s (expected {expected_span:.3f} s); interval "
          f"error median {np.median(error) * 1e3:.3f} ms, 99th percentile {np.percentile(error, 99) * 1e3:.3f} ms")


def test_topic_filter_follows_ros2_bag_rules():
    from rover_msgs_py.errors import BagError
    from rover_nodes.bag_node import DEFAULT_RECORD_TOPICS, TopicFilter

    default = TopicFilter(default=DEFAULT_RECORD_TOPICS)
    assert default.selects("/joint_states") and default.selects("/parameter_events")
    assert not default.selects("/rosout") and not default.selects("/other")
    everything = TopicFilter(all_topics=True, exclude_regex="^/rover/", default=DEFAULT_RECORD_TOPICS)
    assert everything.selects("/other") and not everything.selects("/rover/markers")
    assert not everything.selects("/_hidden/topic")
    assert TopicFilter(all_topics=True, include_hidden=True).selects("/_hidden/topic")
    listed = TopicFilter(topics=("/a",), regex="^/wheel_", exclude_topics=("/wheel_slip",))
    assert listed.selects("/a") and listed.selects("/wheel_contacts/x")
    assert not listed.selects("/wheel_slip") and not listed.selects("/b")
    assert TopicFilter().selects("/anything")                    # the player's default: every topic
    with pytest.raises(BagError, match="not a regular expression"):
        TopicFilter(regex="(")
