"""How every rover node runs: discovery kept on this machine, start-up errors, spin, clean exit on a signal.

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
* A node whose start-up parameters are invalid raises while it is built; the reason is printed on stderr as
  ``"<program>: <reason>"`` (no traceback) and the exit status is 1.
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
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

__all__ = ["DEFAULT_DISCOVERY_RANGE", "default_discovery_range", "run_node"]

#: Discovery range of a node whose user set neither ``ROS_AUTOMATIC_DISCOVERY_RANGE`` nor ``ROS_LOCALHOST_ONLY``.
DEFAULT_DISCOVERY_RANGE = "LOCALHOST"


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


def run_node(factory: Callable[[], Node], program: str, *, args: list[str] | None = None,
             startup_errors: tuple[type[BaseException], ...] = (ParameterException,),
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
        built): reported as ``"<program>: <error>"`` on stderr, exit status 1.  Anything else propagates.
    stderr : text stream, optional
        Where the start-up error goes; default ``sys.stderr``.

    Returns
    -------
    int
        0 after a signal or an external shutdown; 1 when the factory raised one of ``startup_errors``.
    """
    default_discovery_range()
    rclpy.init(args=args)
    try:
        node = factory()
    except startup_errors as error:
        print(f"{program}: {error}", file=sys.stderr if stderr is None else stderr)
        rclpy.try_shutdown()
        return 1
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # A signal shut the context down while the executor was building its wait set (see the module notes).
        if rclpy.ok():
            raise
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
