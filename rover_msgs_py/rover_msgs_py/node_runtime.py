"""How every rover node runs: discovery kept on this machine, its executor, start-up errors, clean exit.

Each node module's ``main()`` is a call of :func:`run_node`, which has the shape of the ROS 2 Jazzy demos::

    rclpy.init(args=args)
    node = factory()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()

with what the rover's nodes add to it:

* Unless the user chose a discovery range (``ROS_AUTOMATIC_DISCOVERY_RANGE``, or the older
  ``ROS_LOCALHOST_ONLY``), discovery is kept to this machine (``LOCALHOST``): :func:`default_discovery_range`.
* The node spins in rclpy's ``EventsExecutor`` (``rclpy.experimental``, implemented in C++) where this rclpy has
  it, else in the ``SingleThreadedExecutor``: :func:`make_executor`.  Both run one callback at a time in the
  main thread, in the order of the events; the Python executor rebuilds its whole wait set for each callback
  (a quarter of the simulator's time in the lockstep loop, about 0.45 ms a period, measured with py-spy), the
  events executor dispatches from C++.  ``ROVER_EXECUTOR`` chooses one (``events``, ``single_threaded``);
  unset, ``events`` where available.  The events executor is spun one event at a time while the context is ok:
  its ``spin()`` in rclpy 7.1 ran no timer here (a busy loop, deaf to SIGTERM).
* A node whose start-up parameters are invalid raises while it is built (a refused parameter value, a QoS
  override that names no policy: :data:`STARTUP_ERRORS`); the reason is printed on stderr as
  ``"<program>: <reason>"`` (no traceback) and the exit status is 1.
* A bad ``/clock`` message (rclpy's time source raises on a negative time, which would end the spin) never reaches
  the time source: every node's :class:`rover_msgs_py.inputs.InputGate` checks ``/clock`` before it, logs and
  counts a refusal, and the node carries on.
* SIGINT and SIGTERM are a clean exit (status 0).  rclpy's signal handler shuts the context down
  asynchronously; an executor that is building its wait set at that moment raises ``RCLError`` (a
  ``RuntimeError``) instead of ``ExternalShutdownException``.  That error is a clean exit too, but only once the
  context is shut down (``not rclpy.ok()``); any other ``RuntimeError`` propagates.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, MutableMapping
from typing import TextIO

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos_overriding_options import InvalidQosOverridesError

__all__ = ["DEFAULT_DISCOVERY_RANGE", "EXECUTORS", "EXECUTOR_VARIABLE", "STARTUP_ERRORS", "ExecutorChoiceError",
           "default_discovery_range", "executor_name", "make_executor", "run_node"]

#: Discovery range of a node whose user set neither ``ROS_AUTOMATIC_DISCOVERY_RANGE`` nor ``ROS_LOCALHOST_ONLY``.
DEFAULT_DISCOVERY_RANGE = "LOCALHOST"

#: Environment variable that chooses the executor of every rover node.
EXECUTOR_VARIABLE = "ROVER_EXECUTOR"

#: The executors a rover node can spin in, by their ``ROVER_EXECUTOR`` names.
EXECUTORS = ("events", "single_threaded")

#: What building a node raises for invalid start-up values: a refused parameter, an invalid QoS override.
STARTUP_ERRORS: tuple[type[BaseException], ...] = (ParameterException, InvalidQosOverridesError)

#: Longest wait of one ``spin_once`` of the events executor, s (it also wakes at once on shutdown).
EVENTS_SPIN_WAKE_S = 1.0


class ExecutorChoiceError(ValueError):
    """``ROVER_EXECUTOR`` names no executor, or one this rclpy does not have."""


def default_discovery_range(environ: MutableMapping[str, str] | None = None) -> str | None:
    """Keep DDS discovery on this machine unless the environment chooses a range.

    Sets ``ROS_AUTOMATIC_DISCOVERY_RANGE`` to :data:`DEFAULT_DISCOVERY_RANGE` when neither it nor the older
    ``ROS_LOCALHOST_ONLY`` is set; a value the user set (either variable) is left alone.

    Parameters
    ----------
    environ : MutableMapping[str, str], optional
        The environment to complete; default ``os.environ`` (read by ``rclpy.init``), or the environment of a
        child process.

    Returns
    -------
    str or None
        ``ROS_AUTOMATIC_DISCOVERY_RANGE`` as it now stands in ``environ``; None when only ``ROS_LOCALHOST_ONLY``
        is set (the middleware then follows that variable).
    """
    env = os.environ if environ is None else environ
    if "ROS_LOCALHOST_ONLY" not in env:
        env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", DEFAULT_DISCOVERY_RANGE)
    return env.get("ROS_AUTOMATIC_DISCOVERY_RANGE")


def _events_executor_class():
    """rclpy's EventsExecutor factory, or None where this rclpy has none."""
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:
        return None
    return EventsExecutor


def executor_name(environ: MutableMapping[str, str] | None = None) -> str:
    """The executor a node started in ``environ`` spins in: one of :data:`EXECUTORS`.

    Parameters
    ----------
    environ : MutableMapping[str, str], optional
        The environment; default ``os.environ``.

    Returns
    -------
    str
        ``ROVER_EXECUTOR`` when set (and not empty), else ``"events"`` where rclpy has the events executor and
        ``"single_threaded"`` where it does not.

    Raises
    ------
    ExecutorChoiceError
        ``ROVER_EXECUTOR`` is not one of :data:`EXECUTORS`, or is ``events`` and this rclpy has none.
    """
    env = os.environ if environ is None else environ
    name = env.get(EXECUTOR_VARIABLE, "").strip()
    available = _events_executor_class() is not None
    if not name:
        return "events" if available else "single_threaded"
    if name not in EXECUTORS:
        raise ExecutorChoiceError(f"{EXECUTOR_VARIABLE}={name!r} names no executor; use one of "
                                  + ", ".join(EXECUTORS))
    if name == "events" and not available:
        raise ExecutorChoiceError(f"{EXECUTOR_VARIABLE}=events, but this rclpy has no rclpy.experimental."
                                  "EventsExecutor; use single_threaded")
    return name


def make_executor(name: str):
    """A new executor of the kind ``name`` (one of :data:`EXECUTORS`) on the default context.

    Raises
    ------
    ExecutorChoiceError
        ``name`` is not one of :data:`EXECUTORS`, or is ``events`` and this rclpy has none.
    """
    if name == "single_threaded":
        return SingleThreadedExecutor()
    if name == "events":
        factory = _events_executor_class()
        if factory is None:
            raise ExecutorChoiceError("this rclpy has no rclpy.experimental.EventsExecutor")
        return factory()
    raise ExecutorChoiceError(f"{name!r} names no executor; use one of " + ", ".join(EXECUTORS))


def _spin(executor, name: str) -> None:
    """Spin ``executor`` until the context shuts down (a signal, or rclpy.shutdown)."""
    if name == "single_threaded":
        executor.spin()
        return
    while rclpy.ok():
        executor.spin_once(timeout_sec=EVENTS_SPIN_WAKE_S)


def run_node(factory: Callable[[], Node], program: str, *, args: list[str] | None = None,
             startup_errors: tuple[type[BaseException], ...] = STARTUP_ERRORS,
             stderr: TextIO | None = None) -> int:
    """Run one node until SIGINT or SIGTERM (or the context shuts down); the process's exit status.

    Parameters
    ----------
    factory : callable
        Builds the node (a :class:`rclpy.node.Node`), called once after ``rclpy.init``; usually the node class.
    program : str
        Name that prefixes the start-up error on stderr, the executable's (``"terrain_server"``).
    args : list of str, optional
        Command-line arguments for ``rclpy.init`` (``--ros-args ...``); default ``sys.argv``.
    startup_errors : tuple of exception types, optional
        What the factory raises for invalid start-up values (invalid parameters, a configuration that cannot be
        built; default :data:`STARTUP_ERRORS`): reported as ``"<program>: <error>"`` on stderr, exit status 1.
        Anything else propagates.
    stderr : text stream, optional
        Where the start-up error goes; default ``sys.stderr``.

    Returns
    -------
    int
        0 after a signal or an external shutdown; 1 when the factory raised one of ``startup_errors``, or
        ``ROVER_EXECUTOR`` chooses no executor this rclpy has.
    """
    err = sys.stderr if stderr is None else stderr
    default_discovery_range()
    try:
        name = executor_name()
    except ExecutorChoiceError as error:
        print(f"{program}: {error}", file=err)
        return 1
    rclpy.init(args=args)
    try:
        node = factory()
    except startup_errors as error:
        print(f"{program}: {error}", file=err)
        rclpy.try_shutdown()
        return 1
    executor = None
    try:
        executor = make_executor(name)
        executor.add_node(node)
        _spin(executor, name)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # A signal shut the context down while the executor was building its wait set (see the module notes).
        if rclpy.ok():
            raise
    finally:
        if executor is not None:
            executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
