"""Typed node parameters: descriptors (``int_param``, ``float_param``, ``str_param``,
``bool_param``) and ``TypedParameters``, which declares them and holds every value to its
descriptor at start-up and on every ``ros2 param set``. Every node declares its parameters
through it."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from .ros_common import clip_text


class ParameterError(ValueError):
    """A parameter refused at start-up; the message names it and what it accepts."""


_CHOICES_PREFIX = "one of: "


def int_param(desc: str, lo: int, hi: int, read_only: bool = True):
    """An integer in ``lo..hi``."""
    from rcl_interfaces.msg import IntegerRange, ParameterDescriptor, ParameterType

    return ParameterDescriptor(
        type=ParameterType.PARAMETER_INTEGER,
        description=desc,
        read_only=read_only,
        integer_range=[IntegerRange(from_value=int(lo), to_value=int(hi), step=1)],
    )


def float_param(desc: str, lo: float, hi: float, read_only: bool = False):
    """A double in ``lo..hi``. Declared through ``TypedParameters`` an integer
    (``-p rate_hz:=20``, ``ros2 param set ... 5``) is converted; declared plainly rclpy
    refuses it."""
    from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType

    return ParameterDescriptor(
        type=ParameterType.PARAMETER_DOUBLE,
        description=f"{desc} [{lo:g} .. {hi:g}]",
        read_only=read_only,
        floating_point_range=[
            FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)
        ],
    )


def str_param(desc: str, read_only: bool = True, choices: Sequence[str] | None = None):
    """A string; with ``choices``, one of them (kept in ``additional_constraints``)."""
    from rcl_interfaces.msg import ParameterDescriptor, ParameterType

    extra = f" ({_CHOICES_PREFIX}{', '.join(choices)})" if choices else ""
    return ParameterDescriptor(
        type=ParameterType.PARAMETER_STRING,
        description=desc + extra,
        read_only=read_only,
        additional_constraints=_CHOICES_PREFIX + ", ".join(choices) if choices else "",
    )


def bool_param(desc: str, read_only: bool = True):
    from rcl_interfaces.msg import ParameterDescriptor, ParameterType

    return ParameterDescriptor(
        type=ParameterType.PARAMETER_BOOL, description=desc, read_only=read_only
    )


def _expected(ptype: int, descriptor) -> str:
    """What a parameter accepts, in words: 'a double in 0..1000 (an integer is converted)'."""
    from rcl_interfaces.msg import ParameterType as T

    if ptype == T.PARAMETER_DOUBLE:
        r = descriptor.floating_point_range
        span = f" in {r[0].from_value:g}..{r[0].to_value:g}" if r else ""
        return f"a double{span} (an integer is converted)"
    if ptype == T.PARAMETER_INTEGER:
        r = descriptor.integer_range
        return "an integer" + (f" in {r[0].from_value}..{r[0].to_value}" if r else "")
    if ptype == T.PARAMETER_STRING:
        c = descriptor.additional_constraints
        return "a string" + (f", {c}" if c.startswith(_CHOICES_PREFIX) else "")
    if ptype == T.PARAMETER_BOOL:
        return "a bool (true or false)"
    return f"parameter type {ptype}"


_TYPE_NAMES = {0: "no value", 1: "a bool", 2: "an integer", 3: "a double", 4: "a string"}


class TypedParameters:
    """Declares a node's parameters and holds every value to its descriptor: its type (an
    integer for a double is converted to a double, anything else refused), its range, its
    choices. At start-up a refused value raises ``ParameterError`` (one line, exit 2); later
    (``ros2 param set``) the set fails with a ``SetParametersResult`` whose reason names the
    accepted type and range, and the node's value stays as it was.

        self.params = params.TypedParameters(self)
        self.params.declare("max_step_hz", 0.0, params.float_param("steps/s cap", 0, 1000))
        self.params.on_change = self._on_param  # (name, value) after each accepted set

    Why: rclpy refuses an integer for a statically typed double (``-p rate_hz:=20``), and for
    a dynamically typed one checks neither the type nor, for an integer, the range: the sim's
    doubles were dynamic and took ``5000`` (an integer) and ``'fast'`` raw. Here a double is
    declared dynamically typed so that an integer reaches ``_check``, and the declared type is
    remembered and enforced on every set.
    """

    def __init__(self, node, on_change: Callable[[str, Any], None] | None = None) -> None:
        self.node = node
        self.on_change = on_change
        self._declared: dict[str, tuple[int, Any]] = {}  # name -> (type, descriptor)
        self.defaults: dict[str, Any] = {}  # name -> the default declared (before overrides)
        self._refusal: str | None = None
        node.add_on_set_parameters_callback(self._check)
        node.add_post_set_parameters_callback(self._changed)

    def declare(self, name: str, default: Any, descriptor) -> Any:
        """Declare ``name`` (command-line overrides apply) and return its checked value."""
        from rcl_interfaces.msg import ParameterType
        from rclpy.exceptions import ParameterException

        ptype = descriptor.type
        if ptype == ParameterType.PARAMETER_DOUBLE:
            descriptor.dynamic_typing = True  # let an integer through to _check (converted)
        self._declared[name] = (ptype, descriptor)
        self.defaults[name] = default
        self._refusal = None
        try:
            self.node.declare_parameter(name, default, descriptor)
        except ParameterException as e:  # refused by rclpy's own checks, or by _check
            descriptor.type = ptype
            raise ParameterError(
                self._refusal or f"{name} refused ({e}); it takes {_expected(ptype, descriptor)}"
            ) from None
        return self.node.get_parameter(name).value

    def __getitem__(self, name: str) -> Any:
        return self.node.get_parameter(name).value

    def writable(self) -> list[str]:
        """The declared parameters that may be set while the node runs."""
        return [n for n, (_, d) in self._declared.items() if not d.read_only]

    def _problem(self, param, ptype: int, descriptor) -> str | None:
        from rcl_interfaces.msg import ParameterType as T

        value, got = param.value, param.type_.value
        want = _expected(ptype, descriptor)
        if got == T.PARAMETER_NOT_SET:
            return f"{param.name} cannot be unset; it takes {want}"
        numeric = ptype == T.PARAMETER_DOUBLE and got == T.PARAMETER_INTEGER
        if got != ptype and not numeric:
            shown = clip_text(value, 40) if got == T.PARAMETER_STRING else value
            return f"{param.name}={shown} refused: {_TYPE_NAMES.get(got, got)}; it takes {want}"
        if ptype == T.PARAMETER_DOUBLE and descriptor.floating_point_range:
            r = descriptor.floating_point_range[0]
            lo, hi = min(r.from_value, r.to_value), max(r.from_value, r.to_value)
            if not lo <= float(value) <= hi:  # NaN fails too
                return f"{param.name}={value} out of range: it takes {want}"
        if ptype == T.PARAMETER_INTEGER and descriptor.integer_range:
            r = descriptor.integer_range[0]
            if not min(r.from_value, r.to_value) <= value <= max(r.from_value, r.to_value):
                return f"{param.name}={value} out of range: it takes {want}"
        c = descriptor.additional_constraints
        if ptype == T.PARAMETER_STRING and c.startswith(_CHOICES_PREFIX):
            choices = [x.strip() for x in c[len(_CHOICES_PREFIX) :].split(",")]
            if value not in choices:
                return f"{param.name}={value!r}: accepted {', '.join(choices)}"
        return None

    def _check(self, params: list):
        from rcl_interfaces.msg import ParameterType as T
        from rcl_interfaces.msg import SetParametersResult
        from rclpy.parameter import Parameter

        for i, param in enumerate(params):
            declared = self._declared.get(param.name)
            if declared is None:
                continue
            ptype, descriptor = declared
            # rclpy writes the value's type into a dynamically typed descriptor before calling
            # us; put the declared one back (what `ros2 param describe` shows).
            descriptor.type = ptype
            problem = self._problem(param, ptype, descriptor)
            if problem:
                self._refusal = problem
                return SetParametersResult(successful=False, reason=problem)
            if ptype == T.PARAMETER_DOUBLE and param.type_.value == T.PARAMETER_INTEGER:
                # rclpy stores the very objects of this list
                params[i] = Parameter(param.name, Parameter.Type.DOUBLE, float(param.value))
        return SetParametersResult(successful=True)

    def _changed(self, params: list) -> None:
        if self.on_change is None:
            return
        for param in params:
            if param.name in self._declared:
                self.on_change(param.name, param.value)
