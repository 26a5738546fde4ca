"""QoS profiles as rosbag2 stores them: the ``offered_qos_profiles`` of a bag's topics.

rosbag2 records, for each topic, the QoS profiles its publishers offered, and the player offers a profile built
from them, so that a latched topic (``transient_local``) replays latched and a best-effort one best effort.
The stored form changed with the metadata version: up to version 8 the list is a YAML *string* inside
``metadata.yaml`` with the policies as the rmw integer enums; from version 9 it is a YAML sequence of maps
with the policies as lower-case names (``keep_last``, ``reliable``, ``transient_local``, ...).  The MCAP
channel metadata holds the list as YAML text of the version 9 form.  :class:`BagQos` is one profile, with
durations in integer nanoseconds; the two adaptation rules of rosbag2 are :func:`request_qos` (what a recorder
asks of a set of publishers) and :func:`playback_qos` (what a player offers for a recorded topic).  Only
:meth:`BagQos.to_rclpy` and :func:`qos_from_rclpy` touch rclpy, and import it when called.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Mapping, Sequence

import yaml

from rover_msgs_py.errors import BagError

__all__ = ["BagQos", "INFINITE_NS", "HISTORY", "RELIABILITY", "DURABILITY", "LIVELINESS",
           "qos_from_mapping", "qos_to_mapping", "qos_list_from_metadata", "qos_list_to_metadata",
           "qos_list_from_text", "qos_list_to_text", "request_qos", "playback_qos", "qos_from_rclpy",
           "describe_qos"]

#: ``RMW_DURATION_INFINITE``: 9223372036 s 854775807 ns, as rosbag2 writes an infinite duration.
INFINITE_NS = 2**63 - 1
_NS_PER_S = 1_000_000_000
# Infinite durations as the rmw implementations reported them in Foxy, which rosbag2 reads as infinite.
_FOXY_INFINITE = {(0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF)}

# Policy names in the order of their rmw enum values (index = integer of metadata versions 4-8); None marks the
# deprecated value rmw no longer names.
#: History policies by rmw value.
HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
#: Reliability policies by rmw value.
RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
#: Durability policies by rmw value.
DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
#: Liveliness policies by rmw value (2, manual by node, was removed from rmw).
LIVELINESS = ("system_default", "automatic", None, "manual_by_topic", "unknown", "best_available")

_POLICIES = {"history": HISTORY, "reliability": RELIABILITY, "durability": DURABILITY, "liveliness": LIVELINESS}
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")
# rmw_qos_profile_default's depth: what rosbag2 gives a profile whose history it does not take from the offers.
_DEFAULT_DEPTH = 10


@dataclass(frozen=True)
class BagQos:
    """One QoS profile of a bag topic.

    Attributes
    ----------
    history : str
        One of :data:`HISTORY` (publishers discovered over DDS report ``unknown``: history is not sent).
    depth : int
        History depth (0 where unknown).
    reliability, durability, liveliness : str
        Names of :data:`RELIABILITY`, :data:`DURABILITY`, :data:`LIVELINESS`.
    deadline_ns, lifespan_ns, liveliness_lease_duration_ns : int
        Durations, ns; 0 is unspecified, :data:`INFINITE_NS` infinite.
    avoid_ros_namespace_conventions : bool
    """

    history: str = "keep_last"
    depth: int = _DEFAULT_DEPTH
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = 0
    lifespan_ns: int = 0
    liveliness: str = "system_default"
    liveliness_lease_duration_ns: int = 0
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        for name, names in _POLICIES.items():
            value = getattr(self, name)
            if value is None or value not in names:
                raise BagError(f"QoS {name} {value!r} is not one of {', '.join(n for n in names if n)}")
        if isinstance(self.depth, bool) or not isinstance(self.depth, int) or self.depth < 0:
            raise BagError(f"QoS depth must be an integer >= 0; got {self.depth!r}")
        for name in _DURATIONS:
            value = getattr(self, f"{name}_ns")
            if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= INFINITE_NS:
                raise BagError(f"QoS {name} must be an integer of nanoseconds in [0, {INFINITE_NS}]; got {value!r}")

    def to_rclpy(self):
        """This profile as an :class:`rclpy.qos.QoSProfile` for a publisher or subscription.

        A history that is not ``keep_last`` or ``keep_all`` (``unknown``, ``system_default``) becomes keep-last
        with the depth, or with rmw's default depth 10 when the depth is 0; ``unknown`` reliability, durability
        and liveliness become the system default.
        """
        from rclpy.duration import Duration, Infinite
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

        def duration(ns: int):
            return Infinite if ns == INFINITE_NS else Duration(nanoseconds=ns)

        def policy(enum, names, value):
            return enum(0 if value == "unknown" else names.index(value))

        history = self.history if self.history in ("keep_last", "keep_all") else "keep_last"
        return QoSProfile(history=HistoryPolicy(HISTORY.index(history)), depth=self.depth or _DEFAULT_DEPTH,
                          reliability=policy(ReliabilityPolicy, RELIABILITY, self.reliability),
                          durability=policy(DurabilityPolicy, DURABILITY, self.durability),
                          liveliness=policy(LivelinessPolicy, LIVELINESS, self.liveliness),
                          deadline=duration(self.deadline_ns), lifespan=duration(self.lifespan_ns),
                          liveliness_lease_duration=duration(self.liveliness_lease_duration_ns),
                          avoid_ros_namespace_conventions=bool(self.avoid_ros_namespace_conventions))


def qos_from_rclpy(profile) -> BagQos:
    """The :class:`BagQos` of an :class:`rclpy.qos.QoSProfile` (as ``get_publishers_info_by_topic`` gives it)."""
    return BagQos(history=HISTORY[int(profile.history)], depth=int(profile.depth),
                  reliability=RELIABILITY[int(profile.reliability)], durability=DURABILITY[int(profile.durability)],
                  deadline_ns=int(profile.deadline.nanoseconds), lifespan_ns=int(profile.lifespan.nanoseconds),
                  liveliness=LIVELINESS[int(profile.liveliness)],
                  liveliness_lease_duration_ns=int(profile.liveliness_lease_duration.nanoseconds),
                  avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


# ------------------------------------------------------------------------------------------------ metadata forms
def _policy_from_yaml(name: str, value: Any) -> str:
    names = _POLICIES[name]
    if isinstance(value, bool):
        raise BagError(f"QoS {name} {value!r} is neither an rmw integer nor a policy name")
    if isinstance(value, int):
        if not 0 <= value < len(names) or names[value] is None:
            raise BagError(f"QoS {name} {value} is not an rmw value (0..{len(names) - 1})")
        return names[value]
    if isinstance(value, str) and value.strip().lower() in names:
        return value.strip().lower()
    raise BagError(f"QoS {name} {value!r} is not one of {', '.join(n for n in names if n)}")


def _duration_from_yaml(name: str, value: Any) -> int:
    if not isinstance(value, Mapping) or "sec" not in value or "nsec" not in value:
        raise BagError(f"QoS {name} must be a map with sec and nsec; got {value!r}")
    sec, nsec = value["sec"], value["nsec"]
    if any(isinstance(v, bool) or not isinstance(v, int) or v < 0 for v in (sec, nsec)):
        raise BagError(f"QoS {name} sec and nsec must be integers >= 0; got {value!r}")
    if (sec, nsec) in _FOXY_INFINITE:
        return INFINITE_NS
    return min(sec * _NS_PER_S + nsec, INFINITE_NS)


def qos_from_mapping(mapping: Mapping[str, Any]) -> BagQos:
    """One profile from its YAML map, with integer (versions 4-8) or named (version 9) policies.

    Like rosbag2, the form is recognised from the values, not from the metadata version.

    Raises
    ------
    BagError
        A field is missing or has a value no version allows.
    """
    if not isinstance(mapping, Mapping):
        raise BagError(f"a QoS profile must be a map; got {mapping!r}")
    missing = [k for k in ("history", "depth", "reliability", "durability", *_DURATIONS, "liveliness",
                           "avoid_ros_namespace_conventions") if k not in mapping]
    if missing:
        raise BagError(f"QoS profile lacks {', '.join(missing)}")
    depth = mapping["depth"]
    if isinstance(depth, bool) or not isinstance(depth, int):
        raise BagError(f"QoS depth must be an integer; got {depth!r}")
    avoid = mapping["avoid_ros_namespace_conventions"]
    if not isinstance(avoid, bool):
        raise BagError(f"QoS avoid_ros_namespace_conventions must be true or false; got {avoid!r}")
    return BagQos(**{name: _policy_from_yaml(name, mapping[name]) for name in _POLICIES}, depth=depth,
                  **{f"{name}_ns": _duration_from_yaml(name, mapping[name]) for name in _DURATIONS},
                  avoid_ros_namespace_conventions=avoid)


def qos_to_mapping(qos: BagQos, version: int = 9) -> dict[str, Any]:
    """One profile as the YAML map of metadata ``version`` (integer policies below 9), in rosbag2's key order."""
    def policy(name: str):
        value = getattr(qos, name)
        return _POLICIES[name].index(value) if version < 9 else value

    def duration(ns: int) -> dict[str, int]:
        return {"sec": ns // _NS_PER_S, "nsec": ns % _NS_PER_S}

    return {"history": policy("history"), "depth": qos.depth, "reliability": policy("reliability"),
            "durability": policy("durability"), "deadline": duration(qos.deadline_ns),
            "lifespan": duration(qos.lifespan_ns), "liveliness": policy("liveliness"),
            "liveliness_lease_duration": duration(qos.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": qos.avoid_ros_namespace_conventions}


def qos_list_from_text(text: str) -> tuple[BagQos, ...]:
    """Profiles from YAML text (a metadata string of versions 4-8, or MCAP channel metadata); ``""`` is none."""
    if not text or not text.strip():
        return ()
    try:
        items = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise BagError(f"offered_qos_profiles is not valid YAML: {' '.join(str(error).split())}") from None
    return qos_list_from_metadata(items if items is not None else [])


def qos_list_from_metadata(value: Any) -> tuple[BagQos, ...]:
    """Profiles from a topic's ``offered_qos_profiles``: a YAML string (versions 4-8) or a sequence (9)."""
    if isinstance(value, str):
        return qos_list_from_text(value)
    if value is None:
        return ()
    if not isinstance(value, (list, tuple)):
        raise BagError(f"offered_qos_profiles must be a YAML string or a sequence of maps; got {value!r}")
    return tuple(qos_from_mapping(item) for item in value)


def qos_list_to_text(profiles: Sequence[BagQos], version: int = 9) -> str:
    """Profiles as YAML text (a block sequence, no trailing newline); ``""`` for none."""
    if not profiles:
        return ""
    return yaml.safe_dump([qos_to_mapping(q, version) for q in profiles], sort_keys=False,
                          default_flow_style=False).rstrip("\n")


def qos_list_to_metadata(profiles: Sequence[BagQos], version: int = 9):
    """Profiles as ``offered_qos_profiles`` of metadata ``version``: a sequence (9) or a YAML string (4-8)."""
    if version >= 9:
        return [qos_to_mapping(q, version) for q in profiles]
    return qos_list_to_text(profiles, version)


# ------------------------------------------------------------------------------------------------ adaptation
def request_qos(offers: Sequence[BagQos]) -> BagQos:
    """What a recorder asks of a topic's publishers so that it connects to all of them.

    Reliable only if every publisher offers reliable, transient local only if every one offers it (then the
    recorder also gets the messages latched before it joined); history is the recorder's own (keep last 10);
    deadline, lifespan and liveliness unspecified, which every offer matches.  No offers: the default profile.
    """
    if not offers:
        return BagQos()
    reliable = all(q.reliability == "reliable" for q in offers)
    latched = all(q.durability == "transient_local" for q in offers)
    return BagQos(reliability="reliable" if reliable else "best_effort",
                  durability="transient_local" if latched else "volatile")


def _compatibility(qos: BagQos) -> tuple:
    return (qos.reliability, qos.durability, qos.deadline_ns, qos.liveliness, qos.liveliness_lease_duration_ns)


def playback_qos(recorded: Sequence[BagQos]) -> BagQos:
    """What a player offers for a topic recorded with these publisher profiles.

    When all the recorded profiles agree on the policies that decide compatibility (reliability, durability,
    deadline, liveliness and its lease), their common profile with history keep-last 10; otherwise, or with no
    profile, the default profile (reliable, volatile, keep last 10).
    """
    if not recorded or len({_compatibility(q) for q in recorded}) != 1:
        return BagQos()
    return replace(recorded[0], history="keep_last", depth=_DEFAULT_DEPTH)


def describe_qos(profiles: Sequence[BagQos]) -> str:
    """A short text of profiles for ``info``: ``reliable transient_local keep_last 1`` per profile, ``;``-joined."""
    if not profiles:
        return "none recorded"
    texts = []
    for q in profiles:
        history = f"{q.history} {q.depth}" if q.history == "keep_last" else q.history
        texts.append(f"{q.reliability} {q.durability} {history}")
    return "; ".join(dict.fromkeys(texts)) + (f" ({len(profiles)} publishers)" if len(profiles) > 1 else "")
