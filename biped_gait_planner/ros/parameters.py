"""ROS parameter declarations derived from the core's parameter model."""

import sys

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
)
from rclpy.exceptions import ParameterNotDeclaredException
from rclpy.node import Node
from rclpy.parameter import Parameter

from ..core.errors import ParameterError
from ..core.params import (GaitParams, NODE_NAME, NODE_ONLY, NODE_ONLY_SPECS, PARAMETER_SPECS,
                           RENAMED, renamed, renamed_notes, SPEC_BY_NAME)


_TYPES = {
    'float': ParameterType.PARAMETER_DOUBLE,
    'int': ParameterType.PARAMETER_INTEGER,
    'str': ParameterType.PARAMETER_STRING,
    'bool': ParameterType.PARAMETER_BOOL,
    'float_list': ParameterType.PARAMETER_DOUBLE_ARRAY,
}
_PARAM_TYPES = {
    'float': Parameter.Type.DOUBLE,
    'int': Parameter.Type.INTEGER,
    'str': Parameter.Type.STRING,
    'bool': Parameter.Type.BOOL,
    'float_list': Parameter.Type.DOUBLE_ARRAY,
}


def descriptor_of(spec) -> ParameterDescriptor:
    """Return the ParameterDescriptor of a core ParamSpec (symbol, unit, range, read-only)."""
    parts = [spec.description]
    if spec.symbol and spec.symbol != '-':
        parts.append(f'paper symbol {spec.symbol}')
    if spec.unit and spec.unit != '-':
        parts.append(f'unit {spec.unit}')
    if spec.choices is not None:
        parts.append('one of ' + ', '.join(str(c) for c in spec.choices))
    d = ParameterDescriptor(name=spec.name, type=_TYPES[spec.kind],
                            description='; '.join(parts), read_only=bool(spec.read_only))
    if spec.kind == 'float' and (spec.low is not None or spec.high is not None):
        low = float(spec.low) if spec.low is not None else -sys.float_info.max
        high = float(spec.high) if spec.high is not None else sys.float_info.max
        d.floating_point_range = [FloatingPointRange(from_value=low, to_value=high, step=0.0)]
    if spec.kind == 'int':
        choices = spec.choices
        low = min(choices) if choices else spec.low
        high = max(choices) if choices else spec.high
        if low is not None or high is not None:
            d.integer_range = [IntegerRange(
                from_value=int(low) if low is not None else -(2 ** 63),
                to_value=int(high) if high is not None else 2 ** 63 - 1, step=1)]
    if spec.kind == 'str' and spec.choices is not None:
        d.additional_constraints = 'one of ' + ', '.join(spec.choices)
    return d


def node_only_descriptor(name) -> ParameterDescriptor:
    """Return the descriptor of a node-only parameter (integer, read-only)."""
    _, low, high, description = NODE_ONLY_SPECS[name]
    return ParameterDescriptor(
        name=name, type=ParameterType.PARAMETER_INTEGER, read_only=True,
        description=description, integer_range=[IntegerRange(from_value=low, to_value=high,
                                                             step=1)])


def coerce_override(spec, value):
    """Return an override value converted to the spec's ROS type, or raise ParameterError."""
    if spec.kind == 'float' and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if spec.kind == 'float_list':
        if value is None or (hasattr(value, '__len__') and len(value) == 0):
            return []
        if isinstance(value, (str, bytes)) or not hasattr(value, '__iter__'):
            raise ParameterError(spec.name, value, 'must be a list of numbers')
        items = list(value)
        if any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in items):
            raise ParameterError(spec.name, items, 'must be a list of numbers')
        return [float(v) for v in items]
    return spec.coerce(value)


def declare_all(node) -> None:
    """
    Declare every parameter of PARAMETER_SPECS plus the node-only ones on ``node``.

    Overrides (``--params-file``, ``-p``) are read here and converted (an integer given for a
    float is accepted, an empty list is a DOUBLE_ARRAY); a value of the wrong type raises
    ParameterError naming the parameter.
    """
    overrides = dict(getattr(node, '_parameter_overrides', {}) or {})
    given = {name: overrides[name].value for name in overrides if name in RENAMED}
    if given:   # parameters of earlier releases: one WARN each, read by their new names
        given.update({new: overrides[new].value for new, _ in RENAMED.values()
                      if new in overrides})
        for note in renamed_notes(given):
            node.get_logger().warning(note)
        for name in list(given):
            overrides.pop(name, None)
        overrides.update({name: Parameter(name, value=value)
                          for name, value in renamed(given).items()})
    for spec in PARAMETER_SPECS:
        value = spec.default
        if spec.name in overrides:
            value = coerce_override(spec, overrides[spec.name].value)
            spec.check(value)
        _declare(node, spec.name, spec.kind, value, descriptor_of(spec))
    for name, (default, low, high, _) in NODE_ONLY_SPECS.items():
        value = default
        if name in overrides:
            value = overrides[name].value
            if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
                raise ParameterError(name, value, f'must be an integer in [{low}, {high}]')
        _declare(node, name, 'int', value, node_only_descriptor(name))
    unknown = sorted(set(overrides) - set(SPEC_BY_NAME) - set(NODE_ONLY)
                     - {'use_sim_time', 'start_type_description_service'})
    if unknown:
        raise ParameterError(unknown[0], overrides[unknown[0]].value, 'unknown parameter')


def _declare(node, name, kind, value, descriptor) -> None:
    if kind == 'float_list':
        node.declare_parameter(name, Parameter.Type.DOUBLE_ARRAY, descriptor,
                               ignore_override=True)
        node.set_parameters([Parameter(name, Parameter.Type.DOUBLE_ARRAY,
                                       [float(v) for v in value])])
        return
    if kind == 'float':
        value = float(value)
    try:
        node.declare_parameter(name, Parameter(name, _PARAM_TYPES[kind], value).value,
                               descriptor, ignore_override=True)
    except Exception as exc:  # noqa: B902 - rclpy raises several types; all name the rule
        raise ParameterError(name, value, str(exc)) from None


def node_values(node) -> dict:
    """Return the node's current core parameter values by dotted name (lists as lists)."""
    values = {}
    for spec in PARAMETER_SPECS:
        value = node.get_parameter(spec.name).value
        if spec.kind == 'float_list':
            value = [float(v) for v in (value or [])]
        values[spec.name] = value
    return values


def parameter_value(param):
    """Return a python value of an rclpy Parameter (arrays as lists)."""
    value = param.value
    if param.type_ in (Parameter.Type.DOUBLE_ARRAY, Parameter.Type.INTEGER_ARRAY,
                       Parameter.Type.BOOL_ARRAY, Parameter.Type.STRING_ARRAY,
                       Parameter.Type.BYTE_ARRAY):
        return list(value) if value is not None else []
    return value


def coerce_updates(params) -> list:
    """Pre-set callback: an integer given for a float parameter is that float (as in -p)."""
    out = []
    for p in params:
        spec = SPEC_BY_NAME.get(p.name)
        if spec is not None and spec.kind == 'float' and p.type_ == Parameter.Type.INTEGER:
            p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
        elif (spec is not None and spec.kind == 'float_list'
              and p.type_ == Parameter.Type.INTEGER_ARRAY):
            p = Parameter(p.name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in p.value])
        out.append(p)
    return out


def descriptor_reason(node, parameter, reason) -> str:
    """Return rclpy's refusal of ``parameter`` (range, read-only) as ``name = value: rule``."""
    name = parameter.name
    value = parameter_value(parameter)
    spec = SPEC_BY_NAME.get(name)
    if name in NODE_ONLY or (spec is not None and spec.read_only):
        if 'read-only' in reason or 'read only' in reason:
            return f'{name} = {value!r}: read-only (fixed when the node starts)'
    if spec is not None:
        candidate = node_values(node)
        candidate[name] = value
        try:
            GaitParams.from_mapping(candidate)
        except ParameterError as exc:
            if exc.name == name:
                return str(exc)
    return f'{name} = {value!r}: {reason}'


def checked_update(node, params):
    """
    Return (new GaitParams or None, reason, updates) of a parameter update on ``node``.

    The update is validated with every other current value (cross-parameter rules); the
    reason names the update first when a rule broke on another parameter. (None, '', {})
    when only node-only parameters change.
    """
    updates = {p.name: parameter_value(p) for p in params if p.name not in NODE_ONLY}
    if not updates:
        return None, '', {}
    candidate = node_values(node)
    candidate.update(updates)
    try:
        return GaitParams.from_mapping(candidate), '', updates
    except ParameterError as exc:
        reason = str(exc)
        if exc.name not in updates:
            changed = ', '.join(f'{k} = {v!r}' for k, v in updates.items())
            reason = f'{changed}: breaks the rule {reason}'
        return None, reason, updates


class UndeclaredParameterError(ParameterNotDeclaredException):
    """An update names a parameter the node does not have; str() is ``name = value: rule``."""

    def __init__(self, parameters):
        super().__init__([p.name for p in parameters])
        self.text = '; '.join(f'{p.name} = {parameter_value(p)!r}: not a parameter of '
                              f'{NODE_NAME} (undeclared)' for p in parameters)

    def __str__(self):
        """Return the names, values and the rule."""
        return self.text


class RefusalLoggingNode(Node):
    """
    A node whose parameter refusals name the parameter, the value and the rule, and are logged.

    rclpy refuses a value outside its descriptor (range, type, read-only) or an undeclared
    name before any on-set callback runs; every refusal passes ``_set_parameters_atomically``,
    where it becomes one WARN line with the text the caller gets (``name = value: rule``).
    The node sets ``_params`` once its parameters are declared: refusals before are its own.
    """

    def _check_undeclared_parameters(self, parameter_list):
        """Refuse undeclared names with a reason that names them (rclpy 7.1 lists none)."""
        names = [p for p in parameter_list
                 if isinstance(p, Parameter) and p.name not in self._parameters]
        if names and not self._allow_undeclared_parameters:
            raise UndeclaredParameterError(names)
        return super()._check_undeclared_parameters(parameter_list)

    def _set_parameters_atomically(self, parameter_list):
        """Set parameters as rclpy does; log a refused change as one WARN line."""
        try:
            result = super()._set_parameters_atomically(parameter_list)
        except UndeclaredParameterError as exc:
            self.get_logger().warning(f'parameter update rejected: {exc}')
            raise
        if not result.successful:
            self.get_logger().warning(f'parameter update rejected: {result.reason}')
        return result

    def _apply_descriptor(self, parameter, descriptor=None, check_read_only=True):
        """Check a value against its descriptor; a refusal says ``name = value: rule``."""
        result = super()._apply_descriptor(parameter, descriptor, check_read_only)
        if not result.successful and getattr(self, '_params', None) is not None:
            result.reason = descriptor_reason(self, parameter, result.reason)
        return result
