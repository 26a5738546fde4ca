"""Bags the suite did not write: rosbag2 metadata versions 4 to 8 with storage files to match.

The ``metadata.yaml`` of each fixture is hand-written in ``tests/rover_msgs_py/bag_fixtures/`` after rosbag2's
documented layout of its version (see the README there).  :func:`make_fixture_bag` copies one into a new bag
folder and writes the storage files it lists with the ``mcap`` package's own :class:`mcap.writer.Writer` (or
``sqlite3`` for the ``.db3`` fixture), the message definitions and CDR bytes from rosbags' Jazzy type store:
no code of ``rover_msgs_py`` takes part.  :func:`fixture_messages` is what every fixture holds, in log-time
order, to compare with.
"""

import shutil
import sqlite3
from pathlib import Path

import yaml

FIXTURES = Path(__file__).resolve().parent / "rover_msgs_py" / "bag_fixtures"
"""Folder of the hand-written metadata files."""

FIXTURE_NAMES = ("v4", "v4_sqlite3", "v5", "v6", "v7", "v8")
"""The fixtures, by the suffix of their metadata file."""

T0_NS = 1_600_000_000_123_456_789
"""Log time of the first message, ns."""

SPLIT_NS = T0_NS + 500_000_000
"""Two-file fixtures put messages before this log time in the first file."""

TOPIC_TYPES = {"/fixture/latched": "std_msgs/msg/String", "/fixture/numbers": "std_msgs/msg/Float64MultiArray",
               "/fixture/imu": "sensor_msgs/msg/Imu"}
"""Topic -> message type of every fixture."""


def _store():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def fixture_messages():
    """``[(topic, log_time_ns, cdr_bytes), ...]`` of every fixture, in log-time order (ties: topic order)."""
    store = _store()
    t = store.types
    stamp = t["builtin_interfaces/msg/Time"]
    def cdr(msg, type_name):
        return bytes(store.serialize_cdr(msg, type_name))

    messages = [("/fixture/latched", T0_NS, cdr(t["std_msgs/msg/String"](data="latched map"), "std_msgs/msg/String"))]
    layout = t["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
    import numpy as np
    for k in range(20):
        when = T0_NS + k * 50_000_000
        numbers = t["std_msgs/msg/Float64MultiArray"](layout=layout, data=np.array([float(k), 0.5 * k]))
        messages.append(("/fixture/numbers", when, cdr(numbers, "std_msgs/msg/Float64MultiArray")))
        when_imu = when + 25_000_000
        header = t["std_msgs/msg/Header"](stamp=stamp(sec=when_imu // 10**9, nanosec=when_imu % 10**9),
                                          frame_id="base_link")
        vector = t["geometry_msgs/msg/Vector3"]
        imu = t["sensor_msgs/msg/Imu"](
            header=header, orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            orientation_covariance=np.full(9, -1.0), angular_velocity=vector(x=0.0, y=0.0, z=0.0),
            angular_velocity_covariance=np.zeros(9), linear_acceleration=vector(x=0.0, y=0.0, z=9.81 + 0.01 * k),
            linear_acceleration_covariance=np.zeros(9))
        messages.append(("/fixture/imu", when_imu, cdr(imu, "sensor_msgs/msg/Imu")))
    return sorted(messages, key=lambda m: m[1])


def _qos_text(metadata, topic):
    for entry in metadata["topics_with_message_count"]:
        if entry["topic_metadata"]["name"] == topic:
            return entry["topic_metadata"]["offered_qos_profiles"]
    raise KeyError(topic)


def _write_mcap(path, metadata, messages):
    from mcap.writer import CompressionType, Writer

    store = _store()
    with open(path, "wb") as stream:
        writer = Writer(stream, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library="tests/bag_fixtures.py (mcap writer)")
        channels = {}
        for topic, type_name in TOPIC_TYPES.items():
            schema = writer.register_schema(name=type_name, encoding="ros2msg",
                                            data=store.generate_msgdef(type_name, ros_version=2)[0].encode())
            channels[topic] = writer.register_channel(
                topic=topic, message_encoding="cdr", schema_id=schema,
                metadata={"offered_qos_profiles": _qos_text(metadata, topic), "topic_type_hash": ""})
        for topic, stamp, data in messages:
            writer.add_message(channel_id=channels[topic], log_time=stamp, data=data, publish_time=stamp)
        writer.finish()


def _write_db3(path, metadata, messages):
    connection = sqlite3.connect(path)
    connection.executescript(
        "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL, "
        "serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);"
        "CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, timestamp INTEGER NOT NULL, "
        "data BLOB NOT NULL);"
        "CREATE INDEX timestamp_idx ON messages (timestamp ASC);")
    ids = {}
    for index, (topic, type_name) in enumerate(TOPIC_TYPES.items(), start=1):
        ids[topic] = index
        connection.execute("INSERT INTO topics VALUES (?, ?, ?, 'cdr', ?)",
                           (index, topic, type_name, _qos_text(metadata, topic)))
    connection.executemany("INSERT INTO messages (topic_id, timestamp, data) VALUES (?, ?, ?)",
                           [(ids[topic], stamp, data) for topic, stamp, data in messages])
    connection.commit()
    connection.close()


def make_fixture_bag(name, folder):
    """Write fixture ``name`` (one of :data:`FIXTURE_NAMES`) as the bag folder ``folder``; the folder."""
    folder = Path(folder)
    folder.mkdir(parents=True)
    source = FIXTURES / f"metadata_{name}.yaml"
    shutil.copy(source, folder / "metadata.yaml")
    metadata = yaml.safe_load(source.read_text())["rosbag2_bagfile_information"]
    files = metadata["relative_file_paths"]
    messages = fixture_messages()
    if len(files) == 1:
        parts = [messages]
    else:
        parts = [[m for m in messages if m[1] < SPLIT_NS], [m for m in messages if m[1] >= SPLIT_NS]]
    write = _write_db3 if metadata["storage_identifier"] == "sqlite3" else _write_mcap
    for file_name, part in zip(files, parts):
        write(folder / file_name, metadata, part)
    return folder
