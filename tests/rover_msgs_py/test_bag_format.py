"""The bag format without ROS: QoS and metadata of rosbag2 versions 4 to 9, MCAP files, bags written and read.

Reference values are rosbag2's own: the QoS strings and metadata layouts of its test bags and ``qos.cpp``, the
hand-written fixtures of ``tests/rover_msgs_py/bag_fixtures`` (``tests/bag_fixtures.py`` writes their storage
files with the ``mcap`` package's writer, not ours), and the ``mcap`` package's own reader for the files the
suite writes, which Foxglove's own TypeScript libraries must also read (``tests/foxglove_reader.py``).
"""

import functools

import numpy as np
import pytest
import yaml
from bag_fixtures import FIXTURE_NAMES, T0_NS, TOPIC_TYPES, fixture_messages, make_fixture_bag
from foxglove_reader import foxglove_read
from mcap.reader import make_reader

from rover_msgs_py.bag_metadata import BagMetadata, TopicInfo, dump_metadata, parse_metadata, read_metadata
from rover_msgs_py.bag_qos import (INFINITE_NS, BagQos, playback_qos, qos_from_mapping, qos_list_from_metadata,
                                   qos_list_to_metadata, qos_list_to_text, request_qos)
from rover_msgs_py.bag_reader import open_bag
from rover_msgs_py.bag_storage import McapFileWriter, iter_mcap_messages, read_mcap_content, salvage_mcap
from rover_msgs_py.bag_types import MessageDecoder, message_definition
from rover_msgs_py.bag_writer import BagWriter, WriterOptions
from rover_msgs_py.errors import BagError

# A profile as rosbag2 Humble wrote it (rosbag2_py/test/resources/mcap/convert_a): keep last 1, reliable,
# transient local, infinite durations, automatic liveliness; integer policies.
HUMBLE_QOS = ("- history: 1\n  depth: 1\n  reliability: 1\n  durability: 1\n  deadline:\n    sec: 9223372036\n"
              "    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n"
              "  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n"
              "  avoid_ros_namespace_conventions: false")
LATCHED = BagQos(history="keep_last", depth=1, reliability="reliable", durability="transient_local",
                 deadline_ns=INFINITE_NS, lifespan_ns=INFINITE_NS, liveliness="automatic",
                 liveliness_lease_duration_ns=INFINITE_NS)


@functools.lru_cache(maxsize=None)
def _store():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def _cdr(type_name, **fields):
    return bytes(_store().serialize_cdr(_store().types[type_name](**fields), type_name))


# --------------------------------------------------------------------------------------------------------- QoS
def test_qos_of_version_8_string_reads_as_rosbag2_reads_it():
    assert qos_list_from_metadata(HUMBLE_QOS) == (LATCHED,)


def test_qos_of_version_9_sequence_with_names():
    node = yaml.safe_load(qos_list_to_text([LATCHED], 9))
    assert node[0]["history"] == "keep_last" and node[0]["reliability"] == "reliable"
    assert node[0]["durability"] == "transient_local" and node[0]["liveliness"] == "automatic"
    assert node[0]["deadline"] == {"sec": 9223372036, "nsec": 854775807}
    assert qos_list_from_metadata(node) == (LATCHED,)


def test_qos_version_8_text_is_rosbag2s_text():
    # Same keys, order and integers as rosbag2 writes for versions below 9.
    assert qos_list_to_text([LATCHED], 8) == HUMBLE_QOS
    assert qos_list_to_metadata([LATCHED], 8) == HUMBLE_QOS
    assert qos_list_to_metadata([LATCHED], 9)[0]["durability"] == "transient_local"


@pytest.mark.parametrize("sec, nsec", [(2147483647, 4294967295), (2147483647, 2147483647)])
def test_foxy_infinite_durations_read_as_infinite(sec, nsec):
    node = yaml.safe_load(HUMBLE_QOS)[0]
    node["deadline"] = {"sec": sec, "nsec": nsec}
    assert qos_from_mapping(node).deadline_ns == INFINITE_NS


def test_qos_unknown_history_and_empty_string():
    node = yaml.safe_load(HUMBLE_QOS)[0]
    node.update(history=3, depth=0)
    assert qos_from_mapping(node).history == "unknown"
    assert qos_list_from_metadata("") == ()


@pytest.mark.parametrize("field, value", [("reliability", 7), ("durability", "sometimes"), ("depth", -1),
                                          ("deadline", {"sec": 1}), ("liveliness", 2)])
def test_qos_refuses_values_no_version_allows(field, value):
    node = yaml.safe_load(HUMBLE_QOS)[0]
    node[field] = value
    with pytest.raises(BagError, match=field):
        qos_from_mapping(node)


def test_request_qos_follows_the_least_strict_publisher():
    best_effort = BagQos(reliability="best_effort", durability="volatile")
    assert request_qos([LATCHED]) == BagQos(reliability="reliable", durability="transient_local")
    assert request_qos([LATCHED, best_effort]) == BagQos(reliability="best_effort", durability="volatile")
    assert request_qos([]) == BagQos()


def test_playback_qos_offers_the_recorded_profile_with_default_history():
    offered = playback_qos([LATCHED, LATCHED])
    assert (offered.reliability, offered.durability, offered.history, offered.depth) == \
        ("reliable", "transient_local", "keep_last", 10)
    assert offered.deadline_ns == INFINITE_NS
    assert playback_qos([LATCHED, BagQos(reliability="best_effort")]) == BagQos()


@pytest.mark.ros
def test_qos_to_rclpy_and_back():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

    from rover_msgs_py.bag_qos import qos_from_rclpy

    profile = LATCHED.to_rclpy()
    assert profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert profile.reliability == ReliabilityPolicy.RELIABLE
    assert (profile.history, profile.depth) == (HistoryPolicy.KEEP_LAST, 1)
    assert qos_from_rclpy(profile) == LATCHED
    discovered = BagQos(history="unknown", depth=0, reliability="best_effort")
    assert (discovered.to_rclpy().history, discovered.to_rclpy().depth) == (HistoryPolicy.KEEP_LAST, 10)


# ---------------------------------------------------------------------------------------------------- metadata
@pytest.mark.parametrize("name", FIXTURE_NAMES)
def test_fixture_metadata_parses(name, repo_root):
    text = (repo_root / "tests" / "rover_msgs_py" / "bag_fixtures" / f"metadata_{name}.yaml").read_text()
    meta = parse_metadata(text)
    assert meta.message_count == 41 and meta.starting_time_ns == T0_NS and meta.duration_ns == 975_000_000
    assert {t.name: t.type for t in meta.topics} == TOPIC_TYPES          # v6's pkg/Type normalised
    assert {t.name: t.message_count for t in meta.topics} == {"/fixture/latched": 1, "/fixture/numbers": 20,
                                                              "/fixture/imu": 20}
    latched = meta.topic("/fixture/latched").offered_qos_profiles[0]
    assert (latched.reliability, latched.durability, latched.history) == ("reliable", "transient_local", "unknown")
    assert meta.topic("/fixture/imu").offered_qos_profiles[0].reliability == "best_effort"
    assert sum(f.message_count for f in meta.files) in (0, 41)
    if meta.version >= 8:
        assert meta.ros_distro == "humble"


@pytest.mark.parametrize("version", range(4, 10))
def test_metadata_round_trip_in_every_version(version):
    meta = BagMetadata(version=version, storage_identifier="mcap", relative_file_paths=("b_0.mcap",),
                       starting_time_ns=5, duration_ns=7, message_count=3,
                       topics=(TopicInfo("/a", "std_msgs/msg/String", "cdr", (LATCHED,), 3,
                                         "RIHS01_00" if version >= 7 else ""),),
                       custom_data={"k": "v"} if version >= 6 else {}, ros_distro="jazzy" if version >= 8 else "")
    if version >= 5:
        from rover_msgs_py.bag_metadata import FileInfo
        meta = BagMetadata(**{**meta.__dict__, "files": (FileInfo("b_0.mcap", 5, 7, 3),)})
    text = dump_metadata(meta)
    assert parse_metadata(text) == meta
    qos_node = yaml.safe_load(text)["rosbag2_bagfile_information"]["topics_with_message_count"][0][
        "topic_metadata"]["offered_qos_profiles"]
    assert isinstance(qos_node, list if version >= 9 else str)


@pytest.mark.parametrize("edit, phrase", [
    (lambda r: r.pop("relative_file_paths"), "relative_file_paths"),
    (lambda r: r.update(version=12), "version 12 is not supported"),
    (lambda r: r["topics_with_message_count"][0]["topic_metadata"].pop("type_description_hash"),
     "type_description_hash"),
    (lambda r: r.pop("files"), "files"),
    (lambda r: r["topics_with_message_count"][0]["topic_metadata"].update(type="String"), "package/msg/Type"),
])
def test_metadata_missing_or_bad_field_is_named(edit, phrase, repo_root):
    tree = yaml.safe_load((repo_root / "tests/rover_msgs_py/bag_fixtures/metadata_v8.yaml").read_text())
    edit(tree["rosbag2_bagfile_information"])
    with pytest.raises(BagError, match=phrase):
        parse_metadata(tree)


def test_metadata_that_is_not_yaml():
    with pytest.raises(BagError, match="not valid YAML"):
        parse_metadata("rosbag2_bagfile_information: [unclosed")


# -------------------------------------------------------------------------------------------------- MCAP files
def test_message_definition_is_the_installed_msg_text_with_dependencies():
    text = message_definition("geometry_msgs/msg/PoseStamped")
    sections = text.split("=" * 80 + "\n")
    assert sections[0].startswith("# A Pose with reference coordinate frame and timestamp")
    assert [s.splitlines()[0] for s in sections[1:]] == [
        "MSG: geometry_msgs/Pose", "MSG: geometry_msgs/Point", "MSG: geometry_msgs/Quaternion",
        "MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]
    with pytest.raises(BagError, match="unknown message type"):
        message_definition("no_such_msgs/msg/Thing")


def _write_file(path, n, **kwargs):
    writer = McapFileWriter(path, **kwargs)
    schema = writer.add_schema("std_msgs/msg/String", message_definition("std_msgs/msg/String"))
    channel = writer.add_channel("/s", schema, qos_text=qos_list_to_text([LATCHED]))
    payloads = [_cdr("std_msgs/msg/String", data=f"message {i}") for i in range(n)]
    for i, data in enumerate(payloads):
        writer.write(channel, 1000 + i, data)
    return writer, payloads


@pytest.mark.parametrize("compression", ["", "zstd", "lz4"])
def test_mcap_file_reads_with_the_mcap_package(tmp_path, compression):
    writer, payloads = _write_file(tmp_path / "f.mcap", 300, compression=compression, chunk_size=2000)
    writer.close("version: 9")
    with open(tmp_path / "f.mcap", "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary.statistics.message_count == 300 and len(summary.chunk_indexes) > 3
        assert all(c.compression == compression for c in summary.chunk_indexes)
        assert [m.data for _, _, m in reader.iter_messages(log_time_order=True)] == payloads
        (record,) = list(reader.iter_metadata())
        assert record.name == "rosbag2" and record.metadata == {"serialized_metadata": "version: 9"}
    content = read_mcap_content(tmp_path / "f.mcap")
    assert content.counts == {"/s": 300} and content.channels[0].type == "std_msgs/msg/String"
    assert [m[2] for m in iter_mcap_messages(tmp_path / "f.mcap")] == payloads


def test_chunk_closes_by_age(tmp_path):
    now = [0.0]
    writer, _ = _write_file(tmp_path / "f.mcap", 1, chunk_interval_s=0.5, clock=lambda: now[0])
    writer.sync()
    size = (tmp_path / "f.mcap").stat().st_size
    writer.flush_due()
    writer.sync()
    assert (tmp_path / "f.mcap").stat().st_size == size          # 0 s old: still open
    now[0] = 0.6
    writer.flush_due()
    writer.sync()                                                # the writing thread has written it
    assert (tmp_path / "f.mcap").stat().st_size > size           # closed and handed to the OS
    writer.abort()
    assert len(salvage_mcap(tmp_path / "f.mcap").messages) == 1


def test_salvage_keeps_whole_chunks_of_a_torn_file(tmp_path):
    path = tmp_path / "f.mcap"
    writer, payloads = _write_file(path, 400, chunk_size=4000)
    writer.close_chunk()
    writer.abort()                                               # as after SIGKILL: no summary, no footer
    with pytest.raises(BagError, match="no MCAP summary"):
        read_mcap_content(path)
    whole = salvage_mcap(path)
    assert [m[2] for m in whole.messages] == payloads and whole.channels[0].topic == "/s"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - 1500])                    # tear the last chunk
    torn = salvage_mcap(path)
    assert 0 < len(torn.messages) < 400 and torn.error and not torn.complete
    assert [m[2] for m in torn.messages] == payloads[: len(torn.messages)]


def test_salvage_refuses_what_is_not_mcap(tmp_path):
    (tmp_path / "x.mcap").write_bytes(b"not an mcap file at all")
    with pytest.raises(BagError, match="not an MCAP file"):
        salvage_mcap(tmp_path / "x.mcap")


# -------------------------------------------------------------------------------------------------------- bags
def _record(path, options=None, n=200):
    writer = BagWriter(path, options)
    handle = writer.add_topic("/chatter", "std_msgs/msg/String", offered_qos_profiles=[LATCHED])
    other = writer.add_topic("/numbers", "std_msgs/msg/Float64MultiArray")
    sent = []
    for i in range(n):
        data = _cdr("std_msgs/msg/String", data=f"hello {i}")
        writer.write(handle, T0_NS + i * 10_000_000, data)
        sent.append(("/chatter", T0_NS + i * 10_000_000, data))
        if i % 2:
            layout = {"layout": _layout(), "data": np.array([float(i)])}
            data = _cdr("std_msgs/msg/Float64MultiArray", **layout)
            writer.write(other, T0_NS + i * 10_000_000 + 5_000_000, data)
            sent.append(("/numbers", T0_NS + i * 10_000_000 + 5_000_000, data))
    return writer.close(), sent


def _layout():
    return _store().types["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)


@pytest.mark.parametrize("options, n_files, suffix", [
    (WriterOptions(), 1, ".mcap"),
    (WriterOptions(max_bag_size_bytes=9000, chunk_size_bytes=1000), 2, ".mcap"),
    (WriterOptions(max_bag_duration_s=0.5), 4, ".mcap"),
    (WriterOptions(storage_preset_profile="zstd_fast", max_bag_duration_s=1.0), 2, ".mcap"),
    (WriterOptions(compression_mode="file", compression_format="zstd", max_bag_duration_s=1.0), 2, ".mcap.zstd"),
    (WriterOptions(compression_mode="message", compression_format="zstd"), 1, ".mcap"),
])
def test_bag_round_trip(tmp_path, options, n_files, suffix):
    meta, sent = _record(tmp_path / "bag", options)
    assert len(meta.relative_file_paths) >= n_files
    assert all(p.endswith(suffix) and p.startswith("bag_") for p in meta.relative_file_paths)
    assert meta.compression_mode == options.compression_mode.upper().replace("NONE", "")
    on_disk = read_metadata(tmp_path / "bag")
    assert on_disk == meta and on_disk.version == 9 and on_disk.storage_identifier == "mcap"
    assert on_disk.topic("/chatter").offered_qos_profiles == (LATCHED,)
    assert on_disk.topic("/chatter").type_description_hash.startswith("RIHS01_")
    assert [f.path for f in on_disk.files] == list(on_disk.relative_file_paths)
    with open_bag(tmp_path / "bag") as bag:
        assert list(bag.messages()) == sent
        assert list(bag.messages(["/numbers"])) == [m for m in sent if m[0] == "/numbers"]
        assert list(bag.messages(start_ns=T0_NS + 1_000_000_000)) == [m for m in sent if m[1] >= T0_NS + 10**9]
    # A reader that is not ours (Foxglove's libraries) reads every file and decodes every message.
    fox = foxglove_read(tmp_path / "bag", all_messages=["/chatter", "/numbers"])
    assert fox["missing_fields"] == [] and [f["path"] for f in fox["files"]] == list(meta.relative_file_paths)
    assert [m["data"] for m in fox["topics"]["/chatter"]["messages"]] == [f"hello {i}" for i in range(200)]
    assert [m["data"] for m in fox["topics"]["/numbers"]["messages"]] == [[float(i)] for i in range(1, 200, 2)]
    assert all(f["ordered"] and f["read"] == f["message_count"] for f in fox["files"])


def test_decoder_reads_what_was_written(tmp_path):
    _, sent = _record(tmp_path / "bag", n=3)
    with open_bag(tmp_path / "bag") as bag:
        decoder = MessageDecoder()
        first = next(bag.messages())
        assert decoder.decode("std_msgs/msg/String", first.data).data == "hello 0"
        assert bag.definition("/chatter")[0] == "ros2msg"


@pytest.mark.parametrize("name", FIXTURE_NAMES)
def test_fixture_bags_read_in_time_order(tmp_path, name):
    bag_path = make_fixture_bag(name, tmp_path / name)
    with open_bag(bag_path) as bag:
        assert list(bag.messages()) == fixture_messages()


# ---------------------------------------------------------------------------------------------------- bad input
def test_writer_refuses_an_existing_path_and_touches_nothing(tmp_path):
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "keep.txt").write_text("mine")
    with pytest.raises(BagError, match="exists already"):
        BagWriter(tmp_path / "bag")
    assert [p.name for p in (tmp_path / "bag").iterdir()] == ["keep.txt"]


def _bag_with(tmp_path, edit=None, tear=0):
    _record(tmp_path / "bag", n=50)
    path = tmp_path / "bag"
    if edit is not None:
        tree = yaml.safe_load((path / "metadata.yaml").read_text())
        edit(tree["rosbag2_bagfile_information"])
        (path / "metadata.yaml").write_text(yaml.safe_dump(tree))
    if tear:
        data = (path / "bag_0.mcap").read_bytes()
        (path / "bag_0.mcap").write_bytes(data[:-tear])
    return path


@pytest.mark.parametrize("make, phrase", [
    (lambda p: p / "nothing", "does not exist"),
    (lambda p: (_bag_with(p), (p / "bag" / "metadata.yaml").unlink(), p / "bag")[2], "has no metadata.yaml"),
    (lambda p: (_bag_with(p), (p / "bag" / "metadata.yaml").write_text("{{{"), p / "bag")[2], "not valid YAML"),
    (lambda p: _bag_with(p, tear=30), "no MCAP summary"),
    (lambda p: (_bag_with(p), (p / "bag" / "bag_0.mcap").write_bytes(b"\x89MCAP0\r\n garbage"), p / "bag")[2],
     "not a readable MCAP file|no MCAP summary"),
    (lambda p: _bag_with(p, lambda r: r["topics_with_message_count"][0].update(message_count=49)),
     "says /chatter has 49 messages; the files hold 50"),
    (lambda p: _bag_with(p, lambda r: r.update(message_count=1)), "says 1 messages in all"),
    (lambda p: _bag_with(p, lambda r: r["relative_file_paths"].append("bag_9.mcap")), "lists bag_9.mcap"),
    (lambda p: _bag_with(p, lambda r: r["topics_with_message_count"].pop(1)), "does not list"),
    (lambda p: _bag_with(p, lambda r: r.update(storage_identifier="rosbag_v1")), "storage 'rosbag_v1'"),
    (lambda p: _bag_with(p, lambda r: r["topics_with_message_count"][0]["topic_metadata"].update(
        type="std_msgs/msg/Int32")), "is std_msgs/msg/Int32; the files say std_msgs/msg/String"),
])
def test_open_bag_refuses_bad_input_with_one_sentence(tmp_path, make, phrase):
    path = make(tmp_path)
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    with pytest.raises(BagError, match=phrase) as error:
        with open_bag(path):
            pass
    assert "\n" not in str(error.value)
    assert {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()} == before

