"""``bag``: record, play, inspect, recover and report rosbag2 bags, with ``ros2 bag``'s subcommands and options.

rosbag2 and ros2cli cannot be installed here, so the suite brings its own recorder (:class:`BagRecorder`: raw
subscriptions, the publishers' QoS recorded) and player (:class:`BagPlayer`: recorded times on an absolute
schedule, the recorded QoS, rosbag2's control services); the bags are rosbag2's own (metadata version 9, MCAP,
CDR, message indexes) and the format is in :mod:`rover_msgs_py` (the ``bag_*`` modules): this module is the ROS
side and the command line.  The README's section on bags is the manual.  An error in the input (a missing bag, a
corrupt or truncated file, metadata that disagrees with its files, an unknown message type, an output path that
exists) is one line on stderr, ``bag <subcommand>: <reason>``, and exit status 1; usage errors exit 2.
"""

from __future__ import annotations

import argparse
import importlib
import math
import re
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from queue import Full, Queue
from typing import Callable, Sequence

import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock as ClockMessage

from rover_msgs_py.bag_info import format_size, info_text
from rover_msgs_py.bag_qos import playback_qos, qos_from_rclpy, request_qos
from rover_msgs_py.bag_reader import open_bag
from rover_msgs_py.bag_recover import recover_bag
from rover_msgs_py.bag_schedule import PlaybackSchedule
from rover_msgs_py.bag_writer import (COMPRESSION_FORMATS, COMPRESSION_MODES, STORAGE_PRESETS, BagWriter,
                                      WriterOptions)
from rover_msgs_py.errors import BagError
from rover_msgs_py import interface
from rover_msgs_py.interface import CLOCK_TOPIC, TOPICS
from rover_msgs_py.parameters import ParameterSpec, ParameterTable
from rover_msgs_py.node_runtime import run_node

__all__ = ["RECORDER_NODE", "PLAYER_NODE", "DEFAULT_RECORD_TOPICS", "TopicFilter", "RecordOptions", "PlayOptions",
           "message_class", "default_bag_name", "BagRecorder", "BagPlayer", "main"]

#: Default node name of the recorder (rosbag2's).
RECORDER_NODE = "rosbag2_recorder"
#: Default node name of the player (rosbag2's); its services are ``/<name>/pause`` etc.
PLAYER_NODE = interface.BAG_PLAYER_NODE
#: Playback rates the player takes (``--rate`` and its ``rate`` parameter), bag seconds per wall second.
PLAYER_RATE_RANGE = (1e-3, 1000.0)
#: What ``bag record`` records when given no topic: the suite's topics, and the parameter changes (a controller
#: switch) of every node.
DEFAULT_RECORD_TOPICS = (*TOPICS, "/parameter_events")
# The recorder's subscription history: the executor may fall behind a burst; DDS then keeps this many.
_SUBSCRIPTION_DEPTH = 1000
_FLUSH_PERIOD_S = 0.1
# Messages kept for the first /clock when stamping with sim time (the oldest go beyond).
_EARLY_LIMIT = 10_000
_ACK_TIMEOUT_S = 2.0
# Messages the player reads ahead of the schedule (rosbag2's --read-ahead-queue-size default).
_READ_AHEAD = 1000
# The player's threads take turns at the interpreter lock every millisecond (Python's default: 5 ms).
_SWITCH_INTERVAL_S = 0.001


def message_class(type_name: str):
    """The Python message class of ``pkg/msg/Type``.

    Raises
    ------
    BagError
        Its package is not installed (or has no such message).
    """
    parts = type_name.split("/")
    if len(parts) != 3 or parts[1] != "msg":
        raise BagError(f"message type {type_name!r} is not of the form package/msg/Type")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.msg"), parts[2])
    except (ImportError, AttributeError):
        raise BagError(f"unknown message type {type_name}: the Python package {parts[0]} is not installed or "
                       f"has no message {parts[2]}") from None


def default_bag_name(now: float | None = None) -> str:
    """``rosbag2_YYYY_MM_DD-HH_MM_SS`` (local time), the folder ``ros2 bag record`` writes by default."""
    return time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S", time.localtime(now))


def _hidden(topic: str) -> bool:
    return any(token.startswith("_") for token in topic.split("/"))


@dataclass(frozen=True)
class TopicFilter:
    """Which topics a recorder records or a player plays.

    Attributes
    ----------
    topics : tuple of str
        Named topics.
    all_topics : bool
        Every topic (hidden ones only with ``include_hidden``).
    regex : str
        Topics matching this regular expression (``re.search``).
    exclude_regex : str
        Topics matching it are left out.
    exclude_topics : tuple of str
        Topics left out.
    default : tuple of str
        Topics chosen when none of ``topics``, ``all_topics``, ``regex`` is given (empty: all).
    include_hidden : bool
    """

    topics: tuple[str, ...] = ()
    all_topics: bool = False
    regex: str = ""
    exclude_regex: str = ""
    exclude_topics: tuple[str, ...] = ()
    default: tuple[str, ...] = ()
    include_hidden: bool = False

    def __post_init__(self) -> None:
        for name in ("regex", "exclude_regex"):
            try:
                re.compile(getattr(self, name))
            except re.error as error:
                raise BagError(f"--{name.replace('_', '-')} {getattr(self, name)!r} is not a regular expression: "
                             f"{error}") from None

    def selects(self, topic: str) -> bool:
        """``topic`` is chosen."""
        if topic in self.exclude_topics or (self.exclude_regex and re.search(self.exclude_regex, topic)):
            return False
        if self.all_topics:
            return self.include_hidden or not _hidden(topic)
        if self.topics or self.regex:
            return topic in self.topics or bool(self.regex and re.search(self.regex, topic))
        return topic in self.default if self.default else (self.include_hidden or not _hidden(topic))


# --------------------------------------------------------------------------------------------------- recording
@dataclass(frozen=True)
class RecordOptions:
    """What ``bag record`` does (its command-line options).

    Attributes
    ----------
    output : Path
        The bag folder to create.
    topics : TopicFilter
    writer : rover_msgs_py.bag_writer.WriterOptions
    use_sim_time : bool
    node_name : str
    polling_interval_s : float
        Period of the search for new topics, s.
    progress_period_s : float
        Period of the progress line, s (0: none).
    """

    output: Path
    topics: TopicFilter
    writer: WriterOptions
    use_sim_time: bool = False
    node_name: str = RECORDER_NODE
    polling_interval_s: float = 0.1
    progress_period_s: float = 1.0


def _steady_clock() -> Clock:
    return Clock(clock_type=ClockType.STEADY_TIME)


def _print(text: str) -> None:
    print(text, flush=True)


class BagRecorder(Node):
    """``bag record``: raw subscriptions to the chosen topics, written into a new bag.

    Topics are looked for every ``polling_interval_s``; each is subscribed with what its publishers offer
    (:func:`rover_msgs_py.bag_qos.request_qos`: reliable only if all are, transient local only if all are, which
    also brings what was latched before) and recorded with their offered profiles.  Messages are stamped with the
    node's clock (sim time with ``use_sim_time``: what arrives before the first ``/clock``, a latched map, is
    written at the first clock time).  Chunks older than the writer's ``chunk_interval_s`` are closed from a
    timer, so a SIGKILL loses about that much; :meth:`destroy_node` (SIGINT, SIGTERM) closes the bag.

    Parameters
    ----------
    options : RecordOptions
    echo : callable(str)
        Where the start, progress and end lines go.

    Raises
    ------
    BagError
        The output exists or cannot be created (nothing is touched).
    """

    def __init__(self, options: RecordOptions, echo: Callable[[str], None] = _print):
        overrides = [Parameter("use_sim_time", value=True)] if options.use_sim_time else []
        super().__init__(options.node_name, parameter_overrides=overrides)
        self.options = options
        self._echo = echo
        self.writer = BagWriter(options.output, options.writer)
        self._handles: dict[str, int] = {}
        self._refused: set[str] = set()
        self._raw_subscriptions = []
        self._early: deque[tuple[int, bytes]] = deque(maxlen=_EARLY_LIMIT)
        self._stamp_clock = self.get_clock()
        self._closed = False
        self._started = time.monotonic()
        self._last_progress = (self._started, 0)
        steady = _steady_clock()
        self.create_timer(options.polling_interval_s, self._discover, clock=steady)
        self.create_timer(_FLUSH_PERIOD_S, self.writer.flush_due, clock=steady)
        if options.progress_period_s > 0:
            self.create_timer(options.progress_period_s, self._progress, clock=steady)
        echo(f"bag record: recording into {options.output}")
        self._discover()

    # ------------------------------------------------------------------------------------------- topics
    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._handles or topic in self._refused or not self.options.topics.selects(topic):
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if publishers:
                self._subscribe(topic, types, publishers)

    def _refuse(self, topic: str, reason: str) -> None:
        self._refused.add(topic)
        self.get_logger().warning(f"not recording {topic}: {reason}")

    def _subscribe(self, topic: str, types: Sequence[str], publishers) -> None:
        if len(types) != 1:
            self._refuse(topic, f"its publishers use several types ({', '.join(types)})")
            return
        type_name = types[0]
        try:
            msg_type = message_class(type_name)
            offers = [qos_from_rclpy(p.qos_profile) for p in publishers]
            hashes = {str(p.topic_type_hash) for p in publishers} - {"INVALID"}
            handle = self.writer.add_topic(topic, type_name, offered_qos_profiles=offers,
                                           type_hash=hashes.pop() if len(hashes) == 1 else "")
        except BagError as error:
            self._refuse(topic, str(error))
            return
        qos = request_qos(offers).to_rclpy()
        qos.depth = _SUBSCRIPTION_DEPTH
        self._handles[topic] = handle
        self._raw_subscriptions.append(interface.create_recorded_subscription(
            self, topic, msg_type, qos, lambda data, h=handle: self._on_message(h, data)))
        self.get_logger().info(f"recording {topic} ({type_name}, {offers[0].reliability}, {offers[0].durability})")

    # ------------------------------------------------------------------------------------------- messages
    def _on_message(self, handle: int, data: bytes) -> None:
        if self._closed:
            return
        stamp = self._stamp_clock.now().nanoseconds
        if stamp == 0:                       # sim time before the first /clock
            if len(self._early) == _EARLY_LIMIT:
                self.get_logger().warning(f"no /clock yet: keeping only the last {_EARLY_LIMIT} messages",
                                          once=True)
            self._early.append((handle, data))
            return
        while self._early:
            h, d = self._early.popleft()
            self.writer.write(h, stamp, d)
        self.writer.write(handle, stamp, data)

    def _progress(self) -> None:
        now = time.monotonic()
        count = self.writer.message_count
        last_time, last_count = self._last_progress
        rate = (count - last_count) / (now - last_time) if now > last_time else 0.0
        self._last_progress = (now, count)
        self._echo(f"bag record: {count} messages ({rate:.0f} msg/s), {format_size(self.writer.size_bytes)}, "
                   f"{len(self._handles)} topics, {now - self._started:.0f} s")

    # ------------------------------------------------------------------------------------------- closing
    def close(self) -> None:
        """Close the bag (once); messages that come later are dropped."""
        if self._closed:
            return
        self._closed = True
        meta = self.writer.close()
        self._echo(f"bag record: wrote {meta.message_count} messages of {len(meta.topics)} topics "
                   f"({format_size(self.writer.size_bytes)}) to {self.options.output}")

    def destroy_node(self):
        """Close the bag, then the node (run_node calls it on SIGINT and SIGTERM)."""
        self.close()
        return super().destroy_node()


# ----------------------------------------------------------------------------------------------------- playing
@dataclass(frozen=True)
class PlayOptions:
    """What ``bag play`` does (its command-line options).

    Attributes
    ----------
    bag : Path
    topics : TopicFilter
    rate : float
    loop : bool
    start_offset_s, delay_s : float
    playback_duration_s : float
        Play this much bag time, s (< 0: all).
    start_paused : bool
    clock_hz : float
        Publish ``/clock`` at this rate, Hz (0: not).
    remap : dict
        Topic -> topic published on.

    The player's node is :data:`rover_msgs_py.interface.BAG_PLAYER_NODE`: its controls are the interface's
    ``/rosbag2_player/...`` services.
    """

    bag: Path
    topics: TopicFilter = field(default_factory=TopicFilter)
    rate: float = 1.0
    loop: bool = False
    start_offset_s: float = 0.0
    delay_s: float = 0.0
    playback_duration_s: float = -1.0
    start_paused: bool = False
    clock_hz: float = 0.0
    remap: dict = field(default_factory=dict)


class BagPlayer(Node):
    """``bag play``: the bag's messages published at their recorded times, in a thread of the node's own.

    Each topic is offered with :func:`rover_msgs_py.bag_qos.playback_qos` of its recorded profiles.  Services
    under the node's name, as rosbag2's player names them: ``pause``, ``resume``, ``toggle_paused``
    (``std_srvs/srv/Empty``), ``is_paused`` and ``play_next`` (``std_srvs/srv/Trigger``, ``success`` the answer);
    the rate is the parameter ``rate``.  rosbag2's own types (``rosbag2_interfaces``) are not installable here;
    standard types with the same fields stand in.  With ``clock_hz`` it publishes ``/clock`` with the bag time
    (the recorded ``/clock`` is then not replayed).  After the last message (unless looping) it waits for the
    reliable subscribers' acknowledgements, then shuts its context down.

    Parameters
    ----------
    options : PlayOptions
    echo : callable(str)
        Where the start and end lines go.

    Attributes
    ----------
    error : Exception or None
        What stopped playback early (a file found corrupt part-way), for the exit status.
    published : int
        Messages published so far.

    Raises
    ------
    BagError
        The bag cannot be opened, or has a topic of a serialization other than CDR or of a type not installed.
    """

    def __init__(self, options: PlayOptions, echo: Callable[[str], None] = _print):
        super().__init__(PLAYER_NODE)
        self.options = options
        self._echo = echo
        self.error: BaseException | None = None
        self.published = 0
        self.bag = open_bag(options.bag)
        try:
            self._setup()
        except BaseException:
            self.bag.close()
            raise
        sys.setswitchinterval(_SWITCH_INTERVAL_S)
        self._thread = threading.Thread(target=self._run, name="bag play", daemon=True)
        self._thread.start()

    def _setup(self) -> None:
        options, meta = self.options, self.bag.metadata
        chosen = [t for t in self.bag.topics if options.topics.selects(t.name)
                  and not (options.clock_hz > 0 and t.name == CLOCK_TOPIC)]
        for topic in chosen:
            if topic.serialization_format != "cdr":
                raise BagError(f"{options.bag}: topic {topic.name} is in {topic.serialization_format!r}; only cdr "
                               "can be published")
        classes = {t.name: message_class(t.type) for t in chosen}
        self._topics = tuple(t.name for t in chosen)
        self._topic_publishers = {t.name: interface.create_recorded_publisher(
            self, options.remap.get(t.name, t.name), classes[t.name], playback_qos(t.offered_qos_profiles).to_rclpy())
            for t in chosen}
        self._cond = threading.Condition()
        self._stop = False
        self._step = False
        self._stepped = threading.Event()
        self._first_ns = meta.starting_time_ns + int(round(options.start_offset_s * 1e9))
        self._end_ns = (self._first_ns + int(round(options.playback_duration_s * 1e9))
                        if options.playback_duration_s >= 0 else None)
        self.schedule = PlaybackSchedule(self._first_ns, time.monotonic() + options.delay_s, options.rate,
                                         paused=options.start_paused)
        self.add_on_set_parameters_callback(self._on_parameters)
        ParameterTable([ParameterSpec("rate", float(options.rate), "playback rate, bag seconds per wall second",
                                      range=PLAYER_RATE_RANGE)]).declare(self)
        interface.create_service(self, interface.PLAYER_PAUSE_SERVICE, self._on_pause)
        interface.create_service(self, interface.PLAYER_RESUME_SERVICE, self._on_resume)
        interface.create_service(self, interface.PLAYER_TOGGLE_PAUSED_SERVICE, self._on_toggle)
        interface.create_service(self, interface.PLAYER_IS_PAUSED_SERVICE, self._on_is_paused)
        interface.create_service(self, interface.PLAYER_PLAY_NEXT_SERVICE, self._on_play_next)
        if options.clock_hz > 0:
            self._clock_pub = interface.create_publisher(self, CLOCK_TOPIC)
            self.create_timer(1.0 / options.clock_hz, self._publish_clock, clock=_steady_clock())
        self._echo(f"bag play: playing {len(chosen)} topics of {options.bag} "
                   f"({sum(t.message_count for t in chosen)} messages, {meta.duration_ns / 1e9:.3f} s) at rate "
                   f"{options.rate:g}" + (", paused" if options.start_paused else ""))

    # ------------------------------------------------------------------------------------------- controls
    def _on_parameters(self, parameters) -> SetParametersResult:
        for parameter in parameters:
            if parameter.name == "rate":     # rclpy has checked the range
                with self._cond:
                    self.schedule.set_rate(parameter.value, time.monotonic())
                    self._cond.notify_all()
        return SetParametersResult(successful=True)

    def _set_paused(self, paused: bool) -> None:
        with self._cond:
            (self.schedule.pause if paused else self.schedule.resume)(time.monotonic())
            self._cond.notify_all()

    def _on_pause(self, request, response):
        self._set_paused(True)
        return response

    def _on_resume(self, request, response):
        self._set_paused(False)
        return response

    def _on_toggle(self, request, response):
        self._set_paused(not self.schedule.paused)
        return response

    def _on_is_paused(self, request, response):
        response.success = self.schedule.paused
        response.message = "paused" if response.success else "playing"
        return response

    def _on_play_next(self, request, response):
        with self._cond:
            if not self.schedule.paused or not self._thread.is_alive():
                response.success = False
                response.message = "play_next works while playback is paused"
                return response
            self._stepped.clear()
            self._step = True
            self._cond.notify_all()
        response.success = self._stepped.wait(1.0)
        response.message = "published the next message" if response.success else "no message left"
        return response

    def _publish_clock(self) -> None:
        with self._cond:
            stamp = max(self.schedule.bag_time_ns(time.monotonic()), self._first_ns)
        msg = ClockMessage()
        msg.clock.sec, msg.clock.nanosec = divmod(stamp, 1_000_000_000)
        self._clock_pub.publish(msg)

    # ------------------------------------------------------------------------------------------- playback
    def _wait_until_due(self, stamp: int) -> bool:
        with self._cond:
            while not self._stop:
                now = time.monotonic()
                if self._step:
                    self._step = False
                    self.schedule.jump(stamp, now)
                    return True
                due = self.schedule.due_s(stamp)
                if due <= now:
                    return True
                self._cond.wait(min(due - now, 0.5))
        return False

    def _read_ahead(self, queue: Queue, stop: threading.Event) -> None:
        """Put the messages to play into ``queue`` (then None), reading ahead of the schedule."""
        try:
            for message in self.bag.messages(self._topics, start_ns=self._first_ns, end_ns=self._end_ns):
                while not stop.is_set():
                    try:
                        queue.put(message, timeout=0.2)
                        break
                    except Full:
                        continue
                if stop.is_set():
                    return
        except Exception as error:  # noqa: BLE001 - handed to the playback thread, which reports it
            queue.put(error)
            return
        queue.put(None)

    def _play_once(self) -> bool:
        # A reader thread parses the files ahead (a whole MCAP chunk at a time, milliseconds of work), so that
        # the playback thread only waits and publishes.
        queue: Queue = Queue(maxsize=_READ_AHEAD)
        stop = threading.Event()
        reader = threading.Thread(target=self._read_ahead, args=(queue, stop), name="bag read", daemon=True)
        reader.start()
        try:
            while True:
                message = queue.get()
                if message is None:
                    return True
                if isinstance(message, Exception):
                    raise message
                if not self._wait_until_due(message.log_time_ns):
                    return False
                self._topic_publishers[message.topic].publish(message.data)
                self.published += 1
                self._stepped.set()
        finally:
            stop.set()
            reader.join(timeout=5.0)

    def _run(self) -> None:
        try:
            finished = self._play_once()
            while finished and self.options.loop:
                with self._cond:
                    self.schedule.jump(self._first_ns, time.monotonic() + self.options.delay_s)
                finished = self._play_once()
            if finished:
                for publisher in self._topic_publishers.values():
                    publisher.wait_for_all_acked(Duration(seconds=_ACK_TIMEOUT_S))
                self._echo(f"bag play: published {self.published} messages")
        except Exception as error:  # noqa: BLE001 - becomes the exit status (main); a shutdown's error does not
            if not self._stop and rclpy.ok(context=self.context):
                self.error = error
        finally:
            if not self._stop:
                rclpy.try_shutdown(context=self.context)

    def destroy_node(self):
        """Stop playback, close the bag, then the node."""
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=5.0)
        self.bag.close()
        return super().destroy_node()


# -------------------------------------------------------------------------------------------------- command line
def _positive(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a number > 0; got {text}")
    return value


def _rate(text: str) -> float:
    value = _positive(text)
    if not PLAYER_RATE_RANGE[0] <= value <= PLAYER_RATE_RANGE[1]:
        raise argparse.ArgumentTypeError("must be in [%g, %g]; got %s" % (*PLAYER_RATE_RANGE, text))
    return value


def _not_negative(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"must be a number >= 0; got {text}")
    return value


def _parser() -> argparse.ArgumentParser:
    formatter = argparse.ArgumentDefaultsHelpFormatter
    parser = argparse.ArgumentParser(prog="bag", formatter_class=formatter, description=(
        "Record, play, inspect, recover and report rosbag2 bags (MCAP, metadata version 9), with ros2 bag's "
        "subcommands and options. ROS arguments go after --ros-args."))
    sub = parser.add_subparsers(dest="command", required=True, metavar="{record,play,info,recover,report}")

    record = sub.add_parser("record", formatter_class=formatter, help="record topics into a new bag",
                            description="Record topics into a new bag: the suite's topics by default.")
    record.add_argument("topics_positional", nargs="*", metavar="TOPIC", help="topics to record")
    record.add_argument("--topics", nargs="+", default=[], metavar="TOPIC", help="topics to record")
    record.add_argument("-a", "--all", action="store_true", help="record every topic (not hidden ones)")
    record.add_argument("-e", "--regex", default="", help="record topics matching this regular expression")
    record.add_argument("-x", "--exclude-regex", "--exclude", dest="exclude_regex", default="",
                        help="leave out topics matching this regular expression")
    record.add_argument("--exclude-topics", nargs="+", default=[], metavar="TOPIC", help="topics to leave out")
    record.add_argument("--include-hidden-topics", action="store_true", help="with --all, hidden topics too")
    record.add_argument("-o", "--output", type=Path, default=None,
                        help="bag folder to create (default: rosbag2_<date>-<time> here)")
    record.add_argument("-s", "--storage", default="mcap", choices=["mcap"], help="storage plugin")
    record.add_argument("-b", "--max-bag-size", type=int, default=0,
                        help="split when a file reaches this many bytes (0: never)")
    record.add_argument("-d", "--max-bag-duration", type=_not_negative, default=0.0,
                        help="split when a file spans this many seconds (0: never)")
    record.add_argument("--storage-preset-profile", default="none", choices=list(STORAGE_PRESETS),
                        help="MCAP chunk compression (zstd_fast, zstd_small); files stay indexed")
    record.add_argument("--compression-mode", default="none", choices=list(COMPRESSION_MODES),
                        help="rosbag2 compression of each file or each message")
    record.add_argument("--compression-format", default="", choices=list(COMPRESSION_FORMATS),
                        help="rosbag2 compression format (with --compression-mode)")
    record.add_argument("--use-sim-time", action="store_true", help="stamp messages with /clock time")
    record.add_argument("--node-name", default=RECORDER_NODE, help="node name of the recorder")
    record.add_argument("-p", "--polling-interval", type=_positive, default=100.0,
                        help="milliseconds between searches for new topics")
    record.add_argument("--custom-data", nargs="+", default=[], metavar="KEY=VALUE",
                        help="custom_data of metadata.yaml")
    record.add_argument("--chunk-interval", type=_positive, default=0.5,
                        help="longest age of an open chunk, s: at most this much is lost to a SIGKILL")
    record.add_argument("--progress-period", type=_not_negative, default=1.0,
                        help="seconds between progress lines (0: none)")

    play = sub.add_parser("play", formatter_class=formatter, help="play a bag",
                          description="Publish a bag's messages at their recorded times, with their QoS.")
    play.add_argument("bag", type=Path, help="bag folder")
    play.add_argument("-r", "--rate", type=_rate, default=1.0,
                      help="bag seconds per wall second, in [%g, %g]" % PLAYER_RATE_RANGE)
    play.add_argument("-l", "--loop", action="store_true", help="play again from the start at the end")
    play.add_argument("--topics", nargs="+", default=[], metavar="TOPIC", help="play only these topics")
    play.add_argument("-e", "--regex", default="", help="play only topics matching this regular expression")
    play.add_argument("-x", "--exclude-regex", "--exclude", dest="exclude_regex", default="",
                      help="leave out topics matching this regular expression")
    play.add_argument("--exclude-topics", nargs="+", default=[], metavar="TOPIC", help="topics to leave out")
    play.add_argument("--start-offset", type=_not_negative, default=0.0,
                      help="start this many seconds into the bag")
    play.add_argument("-d", "--delay", type=_not_negative, default=0.0, help="seconds to wait before playing")
    play.add_argument("--playback-duration", type=float, default=-1.0,
                      help="seconds of the bag to play (negative: all)")
    play.add_argument("-p", "--start-paused", action="store_true", help="start paused")
    play.add_argument("--clock", type=_positive, nargs="?", const=40.0, default=0.0, metavar="HZ",
                      help="publish /clock with the bag time at this rate (40 Hz if no value)")
    play.add_argument("-m", "--remap", nargs="+", default=[], metavar="FROM:=TO", help="publish FROM on TO")

    info = sub.add_parser("info", formatter_class=formatter, help="print what a bag holds",
                          description="Print a bag's files, size, duration, times, topics, counts and QoS.")
    info.add_argument("bag", type=Path, help="bag folder")

    recover = sub.add_parser("recover", formatter_class=formatter, help="rebuild a bag whose recorder was killed",
                             description="Write every whole chunk of a damaged bag into a new bag.")
    recover.add_argument("bag", type=Path, help="damaged bag folder (left as it is)")
    recover.add_argument("-o", "--output", type=Path, default=None, help="new bag folder (default: <bag>_recovered)")

    report = sub.add_parser("report", formatter_class=formatter, help="plot a run (or two side by side)",
                            description="Plot a recorded run against time (normal forces, slip, torques, "
                                        "wheel speeds, stability margin, distance, energy; controller switches "
                                        "marked) into PNG files and a JSON summary; two bags side by side.")
    report.add_argument("bags", type=Path, nargs="+", metavar="BAG", help="one bag, or two to compare")
    report.add_argument("-o", "--output", type=Path, default=None,
                        help="folder for the plots and summary.json (default: <bag>_report); must not exist")
    return parser


def _record_options(args) -> RecordOptions:
    custom = {}
    for item in args.custom_data:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise BagError(f"--custom-data {item!r} is not KEY=VALUE")
        custom[key] = value
    writer = WriterOptions(max_bag_size_bytes=args.max_bag_size, max_bag_duration_s=args.max_bag_duration,
                           storage_preset_profile=args.storage_preset_profile,
                           compression_mode=args.compression_mode, compression_format=args.compression_format,
                           chunk_interval_s=args.chunk_interval, custom_data=custom)
    topics = TopicFilter(topics=tuple(args.topics_positional) + tuple(args.topics), all_topics=args.all,
                         regex=args.regex, exclude_regex=args.exclude_regex, exclude_topics=tuple(args.exclude_topics),
                         default=DEFAULT_RECORD_TOPICS, include_hidden=args.include_hidden_topics)
    return RecordOptions(output=args.output or Path(default_bag_name()), topics=topics, writer=writer,
                         use_sim_time=args.use_sim_time, node_name=args.node_name,
                         polling_interval_s=args.polling_interval / 1000.0, progress_period_s=args.progress_period)


def _play_options(args) -> PlayOptions:
    remap = {}
    for item in args.remap:
        source, sep, target = item.partition(":=")
        if not sep or not source or not target:
            raise BagError(f"--remap {item!r} is not FROM:=TO")
        remap[source] = target
    topics = TopicFilter(topics=tuple(args.topics), regex=args.regex, exclude_regex=args.exclude_regex,
                         exclude_topics=tuple(args.exclude_topics))
    return PlayOptions(bag=args.bag, topics=topics, rate=args.rate, loop=args.loop,
                       start_offset_s=args.start_offset, delay_s=args.delay,
                       playback_duration_s=args.playback_duration, start_paused=args.start_paused,
                       clock_hz=args.clock, remap=remap)


def _offline(args) -> int:
    if args.command == "info":
        with open_bag(args.bag) as bag:
            print(info_text(bag))
    elif args.command == "recover":
        print(recover_bag(args.bag, args.output).text())
    else:
        from rover_msgs_py.bag_report import write_report    # matplotlib: imported only for a report
        print(write_report(args.bags, args.output).text())
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (``bag <subcommand> ...``); returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    args = _parser().parse_args(remove_ros_args(["bag", *argv])[1:])
    program = f"bag {args.command}"
    try:
        if args.command in ("info", "recover", "report"):
            return _offline(args)
        options = _record_options(args) if args.command == "record" else _play_options(args)
    except BrokenPipeError:          # the reader of stdout left (| head)
        return 0
    except BagError as error:
        print(f"{program}: {error}", file=sys.stderr)
        return 1
    nodes: list[Node] = []

    def factory() -> Node:
        nodes.append(BagRecorder(options) if args.command == "record" else BagPlayer(options))
        return nodes[-1]

    status = run_node(factory, program, args=["bag", *argv], startup_errors=(BagError, ParameterException))
    error = getattr(nodes[0], "error", None) if nodes else None
    if error is not None:
        print(f"{program}: {error}", file=sys.stderr)
        return 1
    return status


if __name__ == "__main__":
    sys.exit(main())
