"""One way for every rover node to declare, describe and check its parameters.

A node lists its parameters once, as :class:`ParameterSpec` entries (name, default, unit, range, description,
read-only, allowed strings, a check of one value) in a :class:`ParameterTable`.  The table declares them with
``ParameterDescriptor``\\ s whose ``floating_point_range`` / ``integer_range`` rclpy enforces itself, before any
on-set callback (a value out of range is refused with rclpy's reason, at start-up too); the descriptor's
description carries the unit and the range, so ``ros2 param describe`` shows them.  What a range cannot say is
checked by :meth:`ParameterTable.refusal`, which a node calls first in its on-set callback: a non-finite double
(also in a double array), a string outside its choices, an open lower bound, the spec's own check.  The callback
then checks only the rules between parameters.  Following the ROS 2 demos, the node registers its callback before
declaring, so that values given at start-up go through the same checks.  Names not in the table (``use_sim_time``,
``qos_overrides.*``) are left alone.
"""

from __future__ import annotations

import array
import math
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import KW_ONLY, dataclass
from types import MappingProxyType
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

__all__ = ["ParameterSpec", "ParameterTable", "interval_text"]


def interval_text(low: float, high: float, low_exclusive: bool = False) -> str:
    """An inclusive (or left-open) range as text: ``[0.1, 100.0]``, ``(0.001, 1.0]``."""
    return f"{'(' if low_exclusive else '['}{low}, {high}]"


_TYPE_NAMES = {Parameter.Type.BOOL: "bool", Parameter.Type.INTEGER: "integer", Parameter.Type.DOUBLE: "double",
               Parameter.Type.STRING: "string", Parameter.Type.DOUBLE_ARRAY: "double[]",
               Parameter.Type.STRING_ARRAY: "string[]", Parameter.Type.INTEGER_ARRAY: "integer[]"}


def _default_text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'``"{value}"``'
    return f"``{value!r}``"


def _is_double(value: Any) -> bool:
    return isinstance(value, float)


def _is_sequence(value: Any) -> bool:
    """An array value (rclpy gives ``array.array`` for double and integer arrays, lists for the others)."""
    return isinstance(value, (list, tuple, array.array))


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter of a node.

    Attributes
    ----------
    name : str
    default : bool, int, float, str or list
        Default value; its Python type is the parameter's type (``0.0`` for a double, never ``0``).
    description : str
        Meaning, without unit or range (added from the fields below).
    unit : str
        SI unit of a number (``"m"``, ``"Hz"``, ``"1"`` for a dimensionless ratio); empty if none.
    range : (number, number), optional
        Inclusive range of an integer or a double, enforced by rclpy.
    read_only : bool
        Set once, at start-up.
    choices : tuple of str, optional
        The values a string may take.
    low_exclusive : bool
        The range's lower end is excluded (rclpy's ranges include it; :meth:`refusal` excludes it).
    check : callable, optional
        ``check(value)`` raises ``ValueError`` (the core's errors are ``ValueError``\\ s) with the reason if a
        value is not usable on its own (a file that does not exist, a name no factory knows).

    The fields after ``description`` are keyword-only.
    """

    name: str
    default: Any
    description: str
    _: KW_ONLY
    unit: str = ""
    range: tuple[float, float] | None = None
    read_only: bool = False
    choices: tuple[str, ...] | None = None
    low_exclusive: bool = False
    check: Callable[[Any], None] | None = None

    def __post_init__(self) -> None:
        if isinstance(self.default, tuple):
            object.__setattr__(self, "default", list(self.default))
        Parameter.Type.from_parameter_value(self.default)  # raises TypeError for a type ROS has not
        if self.range is not None and (isinstance(self.default, bool)
                                       or not isinstance(self.default, (int, float))):
            raise TypeError(f"parameter {self.name!r}: a range needs an integer or double default")
        reason = self.refusal(self.default)
        if not reason and self.range is not None and not self.range[0] <= self.default <= self.range[1]:
            reason = f"the default {self.default!r} is outside {interval_text(*self.range)}"
        if reason:
            raise ValueError(f"parameter {self.name!r}: {reason}")

    @property
    def type(self) -> Parameter.Type:
        """The parameter's ROS type (of its default)."""
        return Parameter.Type.from_parameter_value(self.default)

    def range_text(self) -> str:
        """The range as text, ``''`` without one."""
        return "" if self.range is None else interval_text(*self.range, self.low_exclusive)

    def descriptor(self) -> ParameterDescriptor:
        """The ``ParameterDescriptor`` the parameter is declared with (description with unit and range)."""
        text = self.description
        if self.unit:
            text += f", {self.unit}"
        if self.range is not None:
            text += f", in {self.range_text()}"
        d = ParameterDescriptor(description=text, read_only=self.read_only)
        if self.choices is not None:
            d.additional_constraints = "one of: " + ", ".join(self.choices)
        if self.range is not None and isinstance(self.default, float):
            d.floating_point_range = [FloatingPointRange(from_value=float(self.range[0]),
                                                         to_value=float(self.range[1]), step=0.0)]
        elif self.range is not None:
            d.integer_range = [IntegerRange(from_value=int(self.range[0]), to_value=int(self.range[1]), step=1)]
        return d

    def refusal(self, value: Any) -> str:
        """Why ``value`` is refused on its own beyond rclpy's type and range checks; ``''`` if it is not."""
        if _is_double(value) and not math.isfinite(value):
            return f"{self.name} must be a finite number; got {value!r}."
        if _is_sequence(value) and not all(math.isfinite(v) for v in value if _is_double(v)):
            return f"{self.name} must hold finite numbers; got {list(value)!r}."
        if self.choices is not None and value not in self.choices:
            return f"{self.name} must be one of {', '.join(self.choices)}; got {value!r}."
        if self.low_exclusive and self.range is not None and not value > self.range[0]:
            unit = f" {self.unit}" if self.unit else ""
            return f"{self.name} must be in {self.range_text()}{unit}; got {value!r}."
        if self.check is not None:
            try:
                self.check(value)
            except ValueError as error:
                return str(error)
        return ""


class ParameterTable:
    """The parameters of one node, in declaration order.

    Parameters
    ----------
    specs : iterable of ParameterSpec
        Names must be unique.
    """

    def __init__(self, specs: Iterable[ParameterSpec]) -> None:
        self._specs = tuple(specs)
        self._by_name = {spec.name: spec for spec in self._specs}
        if len(self._by_name) != len(self._specs):
            raise ValueError("two parameter specs share a name: " + ", ".join(s.name for s in self._specs))
        #: Default of every parameter by name (read-only mapping).
        self.defaults: Mapping[str, Any] = MappingProxyType({s.name: s.default for s in self._specs})

    def __iter__(self) -> Iterator[ParameterSpec]:
        return iter(self._specs)

    def __len__(self) -> int:
        return len(self._specs)

    def __contains__(self, name: object) -> bool:
        return name in self._by_name

    def __getitem__(self, name: str) -> ParameterSpec:
        return self._by_name[name]

    @property
    def names(self) -> tuple[str, ...]:
        """The parameter names, in declaration order."""
        return tuple(spec.name for spec in self._specs)

    def declare(self, node: Node) -> None:
        """Declare every parameter on ``node`` with its default and descriptor (register the on-set callback first).

        Raises
        ------
        rclpy.exceptions.ParameterException
            When a start-up value is refused (by rclpy's checks or the node's callback).
        """
        for spec in self._specs:
            node.declare_parameter(spec.name, spec.default, spec.descriptor())

    def refusal(self, parameters: Iterable[Parameter]) -> str:
        """Why the first refused value of ``parameters`` is refused on its own (:meth:`ParameterSpec.refusal`).

        Returns ``''`` when every value of a parameter of the table passes; other names are not looked at.
        """
        for p in parameters:
            spec = self._by_name.get(p.name)
            if spec is not None:
                reason = spec.refusal(p.value)
                if reason:
                    return reason
        return ""

    def values(self, node: Node, parameters: Iterable[Parameter] = ()) -> dict[str, Any]:
        """The table's parameters declared on ``node`` so far, as they would be after setting ``parameters``."""
        values = {name: node.get_parameter(name).value for name in self._by_name if node.has_parameter(name)}
        values.update({p.name: p.value for p in parameters if p.name in self._by_name})
        return values

    def rst(self) -> str:
        """The table as a reStructuredText definition list, for a node's docstring (name, type, unit, range,
        default, read-only; then the description)."""
        lines = []
        for spec in self._specs:
            facts = [_TYPE_NAMES.get(spec.type, spec.type.name.lower())]
            if spec.unit:
                facts.append(spec.unit)
            if spec.range is not None:
                facts.append(f"in {spec.range_text()}")
            if spec.choices is not None:
                facts.append(" | ".join(spec.choices))
            facts.append(f"default {_default_text(spec.default)}")
            if spec.read_only:
                facts.append("read-only")
            lines.append(f"``{spec.name}`` ({', '.join(facts)})")
            lines.append(f"    {spec.description[0].upper()}{spec.description[1:]}.")
        return "\n".join(lines)

    def changed(self, parameters: Iterable[Parameter]) -> set[str]:
        """The names of ``parameters`` that are the table's."""
        return {p.name for p in parameters if p.name in self._by_name}
