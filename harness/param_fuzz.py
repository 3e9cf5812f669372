"""
Seeded parameter updates, valid and hostile, and a model of the node's answer to each.

Used by ``test/test_reliability_params.py`` and ``bench/bench_reliability.py``.
"""

import math

from biped_gait_planner.core.errors import ParameterError
from biped_gait_planner.core.params import GaitParams, PARAMETER_SPECS, SPEC_BY_NAME

READ_ONLY = ('record.directory', 'record.storage', 'stream.realtime_priority',
             'record.max_bag_bytes', 'walk.max_request_steps')
UNDECLARED = ('step.lenght_m', 'no.such_param', 'walk.num_steps.x')
ROS_KIND = {'float': 'float', 'int': 'int', 'str': 'str', 'bool': 'bool',
            'float_list': 'float_list'}


# ----------------------------------------------------------------------------- generation
def _valid_value(rng, spec, current):
    name, kind = spec.name, spec.kind
    if name == 'stream.rate_hz':
        return rng.choice([50.0, 100.0, 125.0, 200.0, 250.0, 300.0, 400.0])
    if name == 'walk.num_steps':
        return rng.choice([1, 2, 3, 6, 10, 10000])
    if name == 'hip.optimize_offsets':
        return rng.random() < 0.1
    if spec.choices is not None:
        return rng.choice(list(spec.choices))
    if kind == 'bool':
        return rng.random() < 0.5
    if kind == 'str':
        return rng.choice(['odom', 'map', 'world_2', 'odom'])
    if kind == 'int':
        low = spec.low if spec.low is not None else 0
        return rng.randint(int(low), int(low) + 5)
    if kind == 'float_list':
        if name == 'walk.via_velocities':
            return [round(rng.uniform(-0.05, 0.05), 4) for _ in range(8)]
        if name == 'terrain.obstacles_m':
            return rng.choice([[], [0.6, 0.1, 0.02]])
        return rng.choice([[], [round(rng.uniform(-0.01, 0.01), 4) for _ in range(4)]])
    base = current if isinstance(current, float) and current != 0.0 else float(spec.default)
    if base == 0.0:
        base = 0.01
    value = base * rng.uniform(0.85, 1.15)
    if spec.high is not None:
        value = min(value, float(spec.high) * 0.999)
    return round(value, 6)


def _hostile(rng, spec):
    """Return (value, ros_kind) that is invalid for ``spec`` (or valid after coercion)."""
    kind = spec.kind
    options = {
        'float': [(math.nan, 'float'), (math.inf, 'float'), (-math.inf, 'float'),
                  (-1.0, 'float'), (0.0, 'float'), (1e300, 'float'), (-1e-300, 'float'),
                  ('0.2', 'str'), (True, 'bool'), ([0.1], 'float_list'), (None, 'not_set'),
                  (rng.choice([0, 1, 2, 1000]), 'int')],
        'int': [(-5, 'int'), (0, 'int'), (10001, 'int'), (2 ** 62, 'int'), (3.5, 'float'),
                (2.0, 'float'), ('3', 'str'), (True, 'bool'), (None, 'not_set'),
                ([1, 2], 'int_list')],
        'str': [('', 'str'), ('   ', 'str'), ('x' * 2000, 'str'), ('no_such_choice', 'str'),
                (5, 'int'), (True, 'bool'), (['odom'], 'str_list'), (None, 'not_set')],
        'bool': [(1, 'int'), ('true', 'str'), (0.0, 'float'), ([True], 'str_list'),
                 (None, 'not_set')],
        'float_list': [([math.nan] * 8, 'float_list'), (['a', 'b'], 'str_list'),
                       ([0.0] * 7, 'float_list'), ([0.01] * 5000, 'float_list'),
                       ([1, 2, 3], 'int_list'), ([math.inf], 'float_list'), (0.5, 'float'),
                       (None, 'not_set'), ([1.0, -0.5, 0.2], 'float_list')],
    }[kind]
    return rng.choice(options)


def random_update(rng, current):
    """Return one (name, value, ros_kind) update."""
    r = rng.random()
    if r < 0.03:
        return rng.choice(UNDECLARED), 1.0, 'float'
    if r < 0.08:
        name = rng.choice(READ_ONLY)
        spec = SPEC_BY_NAME.get(name)
        value = (spec.default if spec is not None else 1)
        if isinstance(value, str):
            value = value + '_other'
        elif isinstance(value, int):
            value = value + 1
        return name, value, (ROS_KIND[spec.kind] if spec is not None else 'int')
    spec = rng.choice([s for s in PARAMETER_SPECS if not s.read_only])
    if r < 0.55:
        return spec.name, _valid_value(rng, spec, current[spec.name]), ROS_KIND[spec.kind]
    value, kind = _hostile(rng, spec)
    return spec.name, value, kind


# ----------------------------------------------------------------------------- the model
def _ros_type_ok(spec, kind):
    """Return the value kind rclpy lets through to the node (after the node's coercion)."""
    if kind == ROS_KIND[spec.kind]:
        return True
    return ((spec.kind == 'float' and kind == 'int')
            or (spec.kind == 'float_list' and kind == 'int_list'))


def _coerced(spec, value, kind):
    if spec.kind == 'float' and kind == 'int':
        return float(value)
    if spec.kind == 'float_list' and kind == 'int_list':
        return [float(v) for v in value]
    return value


def predict_update(current, updates):
    """
    Predict an atomic update of ``updates`` [(name, value, kind)] on ``current``.

    Returns (accepted, expected_reason or None, new_values, decider); ``expected_reason`` is
    given when the node's own validation decides (exact text); ``decider`` names the update
    refused by the checks before it (undeclared, read-only, ROS type or range).
    """
    for name, _, _ in updates:
        if name in UNDECLARED:
            return False, None, current, name
    for name, value, kind in updates:
        spec = SPEC_BY_NAME.get(name)
        if name in READ_ONLY or not _ros_type_ok(spec, kind):
            return False, None, current, name
        value = _coerced(spec, value, kind)
        if spec.kind == 'float' and (not math.isfinite(value)  # the range ends at +-max float
                                     or (spec.low is not None and value < spec.low)
                                     or (spec.high is not None and value > spec.high)):
            return False, None, current, name  # the ROS descriptor range
        if spec.kind == 'int' and spec.choices is None and (
                (spec.low is not None and value < spec.low)
                or (spec.high is not None and value > spec.high)):
            return False, None, current, name
        if spec.kind == 'int' and spec.choices is not None and not (
                min(spec.choices) <= value <= max(spec.choices)):
            return False, None, current, name
    candidate = dict(current)
    changed = {}
    for name, value, kind in updates:
        changed[name] = _coerced(SPEC_BY_NAME[name], value, kind)
    candidate.update(changed)
    try:
        GaitParams.from_mapping(candidate)
    except ParameterError as exc:
        if exc.name in changed:
            return False, str(exc), current, None
        text = ', '.join(f'{k} = {v!r}' for k, v in changed.items())
        return False, f'{text}: breaks the rule {exc}', current, None
    return True, None, candidate, None
