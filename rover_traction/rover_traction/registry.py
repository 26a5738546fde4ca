"""The traction controllers by name: the one list every user of a controller name derives from.

:data:`CONTROLLERS` lists each controller once (name, class, parameter dataclass).  :func:`make_controller` builds
one by name; the traction controller node takes its ``controller`` choices from :data:`CONTROLLER_NAMES` and its
gain parameters from :func:`gain_fields` (the tunable fields of the parameter dataclasses, with the units, ranges
and descriptions of their :func:`~rover_traction.controller.gain` metadata); the stack, its launch file and
``rover-eval --controller`` take their choices from :data:`CONTROLLER_NAMES`.  A new controller is a module with
its class and its parameter dataclass, and one entry here.

This module imports the controllers; :mod:`rover_traction.controller` (their base) imports none of them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from rover_traction.controller import (GAIN_METADATA_KEY, ControllerError, TractionController, ZeroController)
from rover_traction.fuzzy import FuzzyParams, FuzzyTractionController
from rover_traction.pi import PIController, PIParams

__all__ = ["ControllerEntry", "CONTROLLERS", "CONTROLLER_NAMES", "GainField", "controller_entry",
           "make_controller", "gain_fields", "params_from_gains"]


@dataclass(frozen=True)
class ControllerEntry:
    """One traction controller of the registry.

    Attributes
    ----------
    name : str
        Name it is built by (its class's ``name``).
    controller_type : type
        Its :class:`~rover_traction.controller.TractionController` subclass, built as
        ``controller_type(params)`` (or ``controller_type()`` without a parameter dataclass).
    params_type : type or None
        Its frozen parameter dataclass; None for a controller without parameters.
    summary : str
        What it is, in a few words.
    """

    name: str
    controller_type: type
    params_type: type | None
    summary: str

    def __post_init__(self) -> None:
        if self.controller_type.name != self.name:
            raise ControllerError(f"registry entry {self.name!r} holds {self.controller_type.__name__}, whose name "
                                  f"is {self.controller_type.name!r}")


#: Every traction controller, in the order they are listed to users.
CONTROLLERS: tuple[ControllerEntry, ...] = (
    ControllerEntry("fuzzy", FuzzyTractionController, FuzzyParams, "fuzzy traction controller of thesis 4.4"),
    ControllerEntry("pi", PIController, PIParams, "wheel speed PI controller (thesis 5.3.2)"),
    ControllerEntry("off", ZeroController, None, "zero torque"),
)
#: Names accepted by :func:`make_controller`, the node's ``controller`` parameter, the stack and ``rover-eval``.
CONTROLLER_NAMES: tuple[str, ...] = tuple(entry.name for entry in CONTROLLERS)
_BY_NAME = {entry.name: entry for entry in CONTROLLERS}
if len(_BY_NAME) != len(CONTROLLERS):
    raise ImportError(f"two traction controllers share a name: {CONTROLLER_NAMES}")


def controller_entry(name: str) -> ControllerEntry:
    """The registry entry of a controller name.

    Raises
    ------
    ControllerError
        If ``name`` is not one of :data:`CONTROLLER_NAMES`.
    """
    entry = _BY_NAME.get(name) if isinstance(name, str) else None
    if entry is None:
        valid = ", ".join(repr(item) for item in CONTROLLER_NAMES)
        raise ControllerError(f"unknown traction controller {name!r}; valid names are {valid}")
    return entry


def make_controller(name: str, params: Any = None) -> TractionController:
    """Build a traction controller by name.

    Parameters
    ----------
    name : str
        One of :data:`CONTROLLER_NAMES`: ``"fuzzy"`` (thesis section 4.4),
        ``"pi"`` (wheel speed PI, thesis section 5.3.2) or ``"off"`` (zero torque).
    params : FuzzyParams, PIParams or None
        Parameters of the named controller; None uses its defaults
        (must be None for ``"off"``).  For a batch of rovers, the numeric
        fields may be arrays that override them per rover or per wheel:
        shape ``(n, 1)`` gives each of ``n`` rovers its own value, ``(6,)``
        each wheel (of every rover), ``(n, 6)`` each wheel of each rover, e.g.
        ``PIParams(kp_nm_s_per_rad=np.full((200, 1), 0.4))``.  They must
        broadcast to the batch the controller is reset or stepped with,
        without enlarging it.  Parameters holding arrays are not hashable and
        cannot be compared with ``==``.

    Returns
    -------
    TractionController
        A fresh controller with zero initial torques, for any batch shape
        (fixed by its first reset or step).

    Raises
    ------
    ControllerError
        If the name is unknown or ``params`` is of the wrong type.

    Examples
    --------
    Two hundred rovers, each with its own proportional gain:

    >>> import numpy as np
    >>> from rover_traction.controller import WheelMeasurements
    >>> from rover_traction.pi import PIParams
    >>> gains = np.linspace(0.2, 0.8, 200)[:, None]
    >>> controller = make_controller("pi", PIParams(kp_nm_s_per_rad=gains))
    >>> controller.reset(np.zeros((200, 6)))
    >>> torques = controller.step(WheelMeasurements(np.zeros((200, 6)), np.full((200, 6), 0.5)), 0.05)
    >>> torques.shape
    (200, 6)
    """
    entry = controller_entry(name)
    if params is None:
        return entry.controller_type() if entry.params_type is None else entry.controller_type(entry.params_type())
    if entry.params_type is None or not isinstance(params, entry.params_type):
        expected = "None" if entry.params_type is None else f"a {entry.params_type.__name__} or None"
        raise ControllerError(f"the {name!r} controller takes {expected} as params, got {type(params).__name__}")
    return entry.controller_type(params)


@dataclass(frozen=True)
class GainField:
    """One tunable field of a controller's parameter dataclass, as a controller node exposes it.

    Attributes
    ----------
    controller : str
        Controller name; the node's parameter is ``<controller>.<field>``.
    field : str
        Field of the controller's parameter dataclass.
    default : float or str
        The field's default as a parameter value (a number, or a string field's text; a None default is
        ``none_value``).
    description : str
        Meaning and rules.
    unit : str
        SI unit ('' for a dimensionless number or a string).
    range : (float, float) or None
        Inclusive range of a number; None for a string.
    none_value : float or None
        The parameter value that means a None field.
    """

    controller: str
    field: str
    default: float | str
    description: str
    unit: str
    range: tuple[float, float] | None
    none_value: float | None

    @property
    def name(self) -> str:
        """Parameter name, ``<controller>.<field>``."""
        return f"{self.controller}.{self.field}"

    def field_value(self, value: Any) -> Any:
        """The dataclass field's value for a parameter value (``none_value`` gives None)."""
        return None if self.none_value is not None and value == self.none_value else value


def _gain_field(controller: str, field: dataclasses.Field) -> GainField:
    meta = field.metadata.get(GAIN_METADATA_KEY)
    if meta is None:
        raise ControllerError(f"field {field.name!r} of the {controller!r} controller's parameters has no gain "
                              "metadata (declare it with rover_traction.controller.gain)")
    default = field.default
    if default is None:
        default = meta["none_value"]
    elif not isinstance(default, str):
        default = float(default)
    return GainField(controller=controller, field=field.name, default=default, description=meta["description"],
                     unit=meta["unit"], range=meta["range"], none_value=meta["none_value"])


def gain_fields(name: str | None = None) -> tuple[GainField, ...]:
    """The tunable fields of one controller's parameter dataclass, or of every controller's (registry order).

    Parameters
    ----------
    name : str, optional
        A controller name; None for all.

    Raises
    ------
    ControllerError
        For an unknown name, or a parameter field declared without :func:`~rover_traction.controller.gain`.
    """
    entries = CONTROLLERS if name is None else (controller_entry(name),)
    return tuple(_gain_field(entry.name, field) for entry in entries if entry.params_type is not None
                 for field in dataclasses.fields(entry.params_type))


def params_from_gains(name: str, values: Mapping[str, Any]) -> Any:
    """The parameter dataclass of controller ``name`` from gain parameter values.

    Parameters
    ----------
    name : str
        A controller name.
    values : mapping
        Parameter values by :attr:`GainField.name` (``"pi.kp_nm_s_per_rad"``); missing ones take their default.

    Returns
    -------
    frozen dataclass or None
        None for a controller without parameters.

    Raises
    ------
    ControllerError
        For an unknown name, or values the dataclass refuses (with its reason).
    """
    entry = controller_entry(name)
    if entry.params_type is None:
        return None
    return entry.params_type(**{g.field: g.field_value(values.get(g.name, g.default)) for g in gain_fields(name)})
