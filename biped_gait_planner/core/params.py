"""
The parameter model: every parameter of the package, its default, its rule.

One name everywhere: the dotted name (``timing.double_support_s``) is the ROS parameter, the
YAML key under ``gait_planner: ros__parameters:`` and the ``-p name:=value`` of the CLI.
Each group is a frozen dataclass; each field carries its paper symbol, unit, description and
range in its metadata, from which :data:`PARAMETER_SPECS` (used by the node to declare its
parameters) is derived, so the table exists once.
"""

from dataclasses import dataclass, field, fields, replace
import math
import sys
from typing import Any, Mapping, Tuple

import yaml

from .errors import ParameterError

NODE_NAME = 'gait_planner'
METHODS = (1, 2, 3)
BOUNDARIES = ('rest', 'clamped', 'natural')
CONTACTS = ('pivot', 'knots')
ZMP_MODELS = ('point', 'multibody')
HIP_MODES = ('zmp', 'offsets', 'optimized')
TERRAIN_TYPES = ('level', 'rough', 'stairs', 'obstacles')
STORAGES = ('mcap', 'sqlite3')
MAX_STEPS = 10000
#: Float parameters whose lower bound is allowed (the others must lie strictly above it).
_LOW_INCLUDED = ('terrain.stair_height_m', 'terrain.clearance_m', 'zmp.margin_m',
                 'foot.toe_off_angle_rad', 'foot.heel_strike_angle_rad',
                 'stream.rate_hz', 'record.tail_s', 'zmp.margin_y_m', 'timing.contact_overlap_s',
                 'zmp.min_margin_m', 'swing.landing_height_m')

REALTIME_PRIORITY = 'stream.realtime_priority'
MAX_BAG_BYTES = 'record.max_bag_bytes'
MAX_REQUEST_STEPS = 'walk.max_request_steps'
#: The node's own parameters (not in the walk's model): name -> (default, low, high,
#: description). All are read-only integers: they bound the node's resources and are fixed at
#: start-up. A params file may hold them (the node's does); the walk ignores them.
NODE_ONLY_SPECS = {
    REALTIME_PRIORITY: (
        0, 0, 99, 'SCHED_FIFO priority of the streaming thread; 0 = normal scheduling, '
        '1-99 = real-time priority (the other threads of the node then run at SCHED_FIFO 1; '
        'falls back with a warning when refused)'),
    MAX_BAG_BYTES: (
        2 ** 30, 0, 2 ** 62, 'largest bag in bytes of serialised messages (default 1 GiB); '
        'when a walk would exceed it, recording of that walk stops with an error (streaming '
        'goes on); 0 = no limit'),
    MAX_REQUEST_STEPS: (
        500, 1, MAX_STEPS, 'most steps a ~/plan request may need; larger requests are '
        'rejected at once (the answer stays within a second)'),
}
NODE_ONLY = {name: spec[0] for name, spec in NODE_ONLY_SPECS.items()}


def _p(default, description, symbol='-', unit='-', low=None, high=None, choices=None,
       read_only=False):
    meta = {'description': description, 'symbol': symbol, 'unit': unit, 'low': low,
            'high': high, 'choices': choices, 'read_only': read_only}
    if isinstance(default, list):
        return field(default_factory=lambda: tuple(default), metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class Timing:
    """Breakpoint times of one walking step (Fig. 4)."""

    double_support_s: float = _p(0.15, 'double-support interval, toe-off time', 'T_d', 's', 0.0)
    apex_time_s: float = _p(0.5, 'time of the swing apex', 'T_m', 's', 0.0)
    step_period_s: float = _p(0.9, 'period of one walking step', 'T_c', 's', 0.0)
    contact_overlap_s: float = _p(0.02, 'the rear heel lifts this long after the front heel '
                                  'strikes, the front foot is flat this long before the rear '
                                  'toe leaves (0: the paper)', unit='s', low=0.0)


@dataclass(frozen=True)
class Foot:
    """Foot geometry and contact angles (Fig. 2-3)."""

    ankle_height_m: float = _p(0.07, 'ankle height above the sole', 'L_an', 'm', 0.0)
    heel_length_m: float = _p(0.08, 'ankle to heel', 'L_ab', 'm', 0.0)
    toe_length_m: float = _p(0.08, 'ankle to toe', 'L_af', 'm', 0.0)
    toe_off_angle_rad: float = _p(0.5, 'foot angle at toe-off', 'q_b', 'rad', 0.0, math.pi / 2)
    heel_strike_angle_rad: float = _p(0.5, 'foot angle at heel strike', 'q_f', 'rad', 0.0,
                                      math.pi / 2)
    width_m: float = _p(0.08, 'sole width (y); walk.lateral: the lateral support', unit='m',
                        low=0.0)
    min_gap_m: float = _p(0.02, 'no two soles come closer (turning in place)', unit='m', low=0.0)


@dataclass(frozen=True)
class Swing:
    """Highest point of the swing ankle."""

    apex_x_m: float = _p(0.24, 'apex x of the swing ankle from the start of the swing', 'L_ao',
                         'm', 0.0)
    apex_height_m: float = _p(0.12, 'apex height of the swing ankle', 'H_ao', 'm', 0.0)
    landing_height_m: float = _p(0.02, 'the swing ankle passes this high above its heel-strike '
                                 'pose swing.landing_time_s before it (0: the paper)', unit='m',
                                 low=0.0)
    landing_time_s: float = _p(0.08, 'see swing.landing_height_m', unit='s', low=0.0)


@dataclass(frozen=True)
class Step:
    """Step lengths: ahead, over obstacles, to the side, back; the turn."""

    length_m: float = _p(0.25, 'length of one step', 'D_s', 'm', 0.0)
    max_length_m: float = _p(0.35, 'longest step the planner may make to step over an obstacle '
                             '(footholds move off boxes)', unit='m', low=0.0)
    max_side_m: float = _p(0.06, 'most a foot moves sideways in one step', unit='m', low=0.0)
    max_back_m: float = _p(0.10, 'longest step back (walking backwards)', unit='m', low=0.0)
    max_turn_rad: float = _p(0.35, 'most a foot turns in one step', unit='rad', low=0.0)


@dataclass(frozen=True)
class Hip:
    """Hip trajectory parameters (Eq. 4-6)."""

    liftoff_offset_m: float = _p(0.10, 'hip behind the support ankle at the start of single '
                                 'support', 'x_sd', 'm', 0.0)
    touchdown_offset_m: float = _p(0.11, 'hip ahead of the support ankle at the end of single '
                                   'support', 'x_ed', 'm', 0.0)
    min_height_m: float = _p(0.62, 'hip height in the middle of double support', 'H_hmin', 'm',
                             0.0)
    max_height_m: float = _p(0.63, 'hip height in the middle of single support', 'H_hmax', 'm',
                             0.0)
    optimize_offsets: bool = _p(False, 'choose x_sd, x_ed that maximise the ZMP margin (Eq. 5); '
                                'true means hip.mode optimized')
    mode: str = _p('zmp', 'hip x: zmp (the ZMP follows the support), offsets (the paper: x_sd, '
                   'x_ed as given) or optimized (x_sd, x_ed maximise the whole-walk margin)',
                   choices=HIP_MODES)


@dataclass(frozen=True)
class Leg:
    """Planar two-link legs."""

    thigh_length_m: float = _p(0.30, 'hip to knee', unit='m', low=0.0)
    shank_length_m: float = _p(0.30, 'knee to ankle', unit='m', low=0.0)
    hip_width_m: float = _p(0.12, 'distance between the hip joints; the feet stand at y = '
                            '+-hip_width_m / 2', unit='m', low=0.0)


@dataclass(frozen=True)
class Walk:
    """How a walk is interpolated and how long it is."""

    method: int = _p(3, "the paper's interpolation method", '1, 2, 3', choices=METHODS)
    boundary: str = _p('rest', 'end conditions of method 3', choices=BOUNDARIES)
    contact: str = _p('pivot', 'contact model: pivot (no slip) or knots', choices=CONTACTS)
    num_steps: int = _p(6, 'number of steps of a walk', low=1, high=MAX_STEPS)
    via_velocities: tuple = _p([0.0] * 8, 'method 1 via velocities: ankle x at T_d, T_m, T_c; '
                               'ankle z at T_d, T_m, T_c; pitch at T_d, T_c', 'v_xd ...',
                               'm/s, rad/s')
    plan_on_startup: bool = _p(True, 'the node plans walk.num_steps from x = 0 when it starts')
    allow_infeasible: bool = _p(False, 'plan a walk the robot cannot execute (ZMP outside '
                                'the support, a joint limit exceeded), warning, not refusing')
    lateral: bool = _p(True, 'plan in 3D: the hip sways (hip_y) to keep the lateral ZMP over '
                       'the feet, twelve joints (hip yaw and roll, ankle roll); false: sagittal')
    cmd_vel_timeout_s: float = _p(0.5, '~/cmd_vel: no twist for this long stops the velocity '
                                  'walk', unit='s', low=0.0)


@dataclass(frozen=True)
class Zmp:
    """Stability model."""

    model: str = _p('multibody', "ZMP model: the URDF's rigid bodies (multibody) or one mass at "
                    'the hip (point)', choices=ZMP_MODELS)
    margin_m: float = _p(0.02, 'hip.mode zmp: the ZMP reference keeps this far inside the foot '
                         'ends where the support allows', unit='m', low=0.0)
    min_margin_m: float = _p(0.01, "a plan whose exact ZMP comes closer to the support's edge "
                             'is infeasible (negative: that far outside is allowed)', unit='m',
                             low=-10.0, high=0.1)
    margin_y_m: float = _p(0.02, 'walk.lateral: the lateral ZMP reference keeps this far inside '
                           "the stance sole's side edges", unit='m', low=0.0)


@dataclass(frozen=True)
class Mass:
    """Link masses of the multibody ZMP model (per link, each leg has one of each)."""

    trunk_kg: float = _p(10.0, 'trunk mass at the hip', unit='kg', low=0.0)
    thigh_kg: float = _p(2.0, 'thigh mass at its middle', unit='kg', low=0.0)
    shank_kg: float = _p(1.5, 'shank mass at its middle', unit='kg', low=0.0)
    foot_kg: float = _p(0.5, 'foot mass at the ankle', unit='kg', low=0.0)


@dataclass(frozen=True)
class Terrain:
    """The ground the walk crosses (x measured from where the walk starts)."""

    type: str = _p('level', 'level, rough, stairs or obstacles',  # noqa: A003 (terrain.type)
                   choices=TERRAIN_TYPES)
    foothold_heights_m: tuple = _p([], 'rough: ground height at each foothold', 'h_g', 'm')
    foothold_slopes_rad: tuple = _p([], 'rough: ground slope at each foothold', 'q_g', 'rad')
    stair_height_m: float = _p(0.04, 'stairs: riser height', 'S_h', 'm', 0.0)
    num_stairs: int = _p(3, 'stairs: number of risers', low=0, high=MAX_STEPS)
    obstacles_m: tuple = _p([], 'obstacles: x_start, length, height per box', unit='m')
    clearance_m: float = _p(0.02, 'obstacles: clearance of every sole point over a box',
                            unit='m', low=0.0)


@dataclass(frozen=True)
class Stream:
    """Node streaming (not used by the core)."""

    rate_hz: float = _p(100.0, 'rate of the setpoint streams', unit='Hz', low=1.0, high=1000.0)
    frame_id: str = _p('odom', 'frame of the paths and of the plan service')
    odom_rate_hz: float = _p(50.0, 'rate of ~/odom: every n-th setpoint sample, n the whole '
                             'number nearest stream.rate_hz / stream.odom_rate_hz (>= 1)',
                             unit='Hz', low=0.0, high=1000.0)
    autostart: bool = _p(True, 'a successful ~/plan starts streaming at once')


@dataclass(frozen=True)
class Record:
    """Node recording (not used by the core); an update applies from the next walk on."""

    enabled: bool = _p(True, 'record every streamed walk to a bag')
    directory: str = _p('bags', 'folder of the bags', read_only=True)
    storage: str = _p('mcap', 'bag storage plugin', choices=STORAGES, read_only=True)
    tail_s: float = _p(1.0, "a walk's bag closes this long after the walk reaches its final "
                       'pose; streaming goes on unrecorded until the next walk', unit='s',
                       low=0.0)


@dataclass(frozen=True)
class GaitParams:
    """All parameters, grouped as their dotted names are."""

    timing: Timing = field(default_factory=Timing)
    foot: Foot = field(default_factory=Foot)
    swing: Swing = field(default_factory=Swing)
    step: Step = field(default_factory=Step)
    hip: Hip = field(default_factory=Hip)
    leg: Leg = field(default_factory=Leg)
    walk: Walk = field(default_factory=Walk)
    zmp: Zmp = field(default_factory=Zmp)
    mass: Mass = field(default_factory=Mass)
    terrain: Terrain = field(default_factory=Terrain)
    stream: Stream = field(default_factory=Stream)
    record: Record = field(default_factory=Record)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any],
                     base: 'GaitParams | None' = None) -> 'GaitParams':
        """
        Build validated parameters from dotted names, starting from ``base`` (defaults).

        Raises
        ------
        ParameterError
            For an unknown name, a value of the wrong type, or a broken rule.

        """
        base = cls() if base is None else base
        groups = {f.name: getattr(base, f.name) for f in fields(cls)}
        changes: dict = {}
        values = renamed(values)
        for name, value in values.items():
            spec = SPEC_BY_NAME.get(name)
            if spec is None:
                raise ParameterError(name, value, 'unknown parameter')
            changes.setdefault(spec.group, {})[spec.field] = spec.coerce(value)
        for group, group_changes in changes.items():
            groups[group] = replace(groups[group], **group_changes)
        params = cls(**groups)
        validate(params)
        return params

    def with_overrides(self, values: Mapping[str, Any]) -> 'GaitParams':
        """Return a validated copy with some parameters changed."""
        return GaitParams.from_mapping(values, base=self)

    def to_mapping(self) -> dict:
        """Return every parameter by dotted name (lists as lists)."""
        return {spec.name: spec.get(self) for spec in PARAMETER_SPECS}

    def to_yaml(self, extra: Mapping[str, Any] | None = None) -> str:
        """
        Return the parameters as a ROS params file for the node ``gait_planner``.

        Parameters
        ----------
        extra : mapping, optional
            Parameters that are not in this model (the node's own, e.g.
            ``record.max_bag_bytes``), written after the model's.

        """
        values = self.to_mapping()
        values.update(extra or {})
        return yaml.safe_dump({NODE_NAME: {'ros__parameters': values}}, sort_keys=False)


@dataclass(frozen=True)
class ParamSpec:
    """Description of one parameter, derived from the dataclass field."""

    name: str
    group: str
    field: str
    default: Any
    kind: str
    description: str
    symbol: str
    unit: str
    low: Any
    high: Any
    choices: Any
    read_only: bool

    def get(self, params: GaitParams):
        """Return this parameter's value in ``params`` (tuples as lists)."""
        value = getattr(getattr(params, self.group), self.field)
        return list(value) if self.kind == 'float_list' else value

    def rules(self) -> tuple:
        """Return the single-parameter rules as (test, text) pairs, e.g. ``>= 0``."""
        out = []
        if self.choices is not None:
            out.append((lambda v: v in self.choices,
                        'one of ' + ', '.join(str(c) for c in self.choices)))
        if self.kind in ('float', 'int') and self.low is not None:
            low = self.low
            if self.kind == 'float' and self.name not in _LOW_INCLUDED:
                out.append((lambda v: v > low, f'> {low:g}'))
            else:
                out.append((lambda v: v >= low, f'>= {low:g}'))
        if self.kind in ('float', 'int') and self.high is not None:
            high = self.high
            if self.name.endswith('_angle_rad'):
                out.append((lambda v: v < high, f'< {high:g}'))
            else:
                out.append((lambda v: v <= high, f'<= {high:g}'))
        if self.kind == 'str' and self.choices is None:
            out.append((lambda v: v.strip() != '', 'not empty'))
        return tuple(out)

    @property
    def rule(self) -> str:
        """Return the single-parameter rules as text (``''``: any value of the type)."""
        return ' and '.join(text for _, text in self.rules())

    def check(self, value) -> None:
        """Raise ParameterError naming the parameter when ``value`` breaks a rule of its own."""
        if not all(test(value) for test, _ in self.rules()):
            raise ParameterError(self.name, value, f'must be {self.rule}')

    def coerce(self, value):
        """Convert ``value`` to this parameter's type or raise ParameterError."""
        if self.kind == 'bool':
            if isinstance(value, bool):
                return value
            raise ParameterError(self.name, value, 'must be a boolean (true or false)')
        if self.kind == 'str':
            if isinstance(value, str):
                return value
            raise ParameterError(self.name, value, 'must be a string')
        if self.kind == 'int':
            if isinstance(value, bool) or not isinstance(value, (int, float)) or (
                    isinstance(value, float) and not value.is_integer()):
                raise ParameterError(self.name, value, 'must be an integer')
            return int(value)
        if self.kind == 'float':
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(self.name, value, 'must be a number')
            if not math.isfinite(value):
                raise ParameterError(self.name, value, 'must be a finite number')
            return float(value)
        if isinstance(value, (str, bytes)) or not hasattr(value, '__iter__'):
            raise ParameterError(self.name, value, 'must be a list of numbers')
        items = list(value)
        for item in items:
            if isinstance(item, bool) or not isinstance(item, (int, float)) or not math.isfinite(
                    item):
                raise ParameterError(self.name, items, 'must be a list of finite numbers')
        return tuple(float(item) for item in items)


def _kind(default):
    for kind, of_type in (('bool', bool), ('int', int), ('float', float), ('str', str)):
        if isinstance(default, of_type):   # bool before int: a bool is an int
            return kind
    return 'float_list'


def _specs():
    specs = []
    defaults = GaitParams()
    for group_field in fields(GaitParams):
        group = getattr(defaults, group_field.name)
        for f in fields(group):
            default = getattr(group, f.name)
            specs.append(ParamSpec(
                name=f'{group_field.name}.{f.name}', group=group_field.name, field=f.name,
                default=list(default) if isinstance(default, tuple) else default,
                kind=_kind(default), **f.metadata))
    return tuple(specs)


PARAMETER_SPECS = _specs()
SPEC_BY_NAME = {spec.name: spec for spec in PARAMETER_SPECS}


def _check(ok, name, value, rule):
    if not ok:
        raise ParameterError(name, value, rule)


def toe_off_ankle_x_m(foot: Foot) -> float:
    """Return the ankle x at toe-off on level ground, Eq. (1) at t = T_d."""
    q = foot.toe_off_angle_rad
    return foot.ankle_height_m * math.sin(q) + foot.toe_length_m * (1.0 - math.cos(q))


def heel_strike_ankle_x_m(foot: Foot, swing_length_m: float) -> float:
    """Return the ankle x at heel strike on level ground, Eq. (1) at t = T_c."""
    q = foot.heel_strike_angle_rad
    return (swing_length_m - foot.ankle_height_m * math.sin(q)
            - foot.heel_length_m * (1.0 - math.cos(q)))


def contact_ankle_heights_m(foot: Foot):
    """Return the ankle heights above the ground at toe-off and at heel strike, Eq. (2)."""
    qb, qf = foot.toe_off_angle_rad, foot.heel_strike_angle_rad
    return (foot.toe_length_m * math.sin(qb) + foot.ankle_height_m * math.cos(qb),
            foot.heel_length_m * math.sin(qf) + foot.ankle_height_m * math.cos(qf))


def validate(params: GaitParams) -> None:
    """
    Check every single and cross-parameter rule; raise ParameterError on the first broken.

    Reachability of the planned ankle poses depends on the whole walk and is checked by the
    planner, which raises ParameterError naming ``leg.thigh_length_m``.
    """
    for spec in PARAMETER_SPECS:
        spec.check(spec.get(params))
    t, foot, swing, hip = params.timing, params.foot, params.swing, params.hip
    _check(t.step_period_s > t.double_support_s, 'timing.step_period_s', t.step_period_s,
           f'must be > timing.double_support_s ({t.double_support_s:g})')
    _check(t.contact_overlap_s < t.double_support_s, 'timing.contact_overlap_s',
           t.contact_overlap_s, f'must be < timing.double_support_s ({t.double_support_s:g})')
    _check(t.double_support_s < t.apex_time_s < t.step_period_s, 'timing.apex_time_s',
           t.apex_time_s, f'must satisfy timing.double_support_s ({t.double_support_s:g}) < '
           f'timing.apex_time_s < timing.step_period_s ({t.step_period_s:g})')
    d_s = params.step.length_m
    x_lo, x_hi = toe_off_ankle_x_m(foot), heel_strike_ankle_x_m(foot, 2.0 * d_s)
    _check(x_lo < swing.apex_x_m < x_hi, 'swing.apex_x_m', swing.apex_x_m,
           f'must lie strictly between the toe-off ankle x ({x_lo:.6g}) and the heel-strike '
           f'ankle x ({x_hi:.6g}) of a step of 2 * step.length_m')
    z_b, z_f = contact_ankle_heights_m(foot)
    _check(swing.apex_height_m > max(z_b, z_f), 'swing.apex_height_m', swing.apex_height_m,
           f'must be above both contact ankle heights ({z_b:.6g} at toe-off, {z_f:.6g} at '
           f'heel strike)')
    if swing.landing_height_m > 0.0:
        late = t.step_period_s - t.apex_time_s
        _check(0.0 < swing.landing_time_s < late, 'swing.landing_time_s', swing.landing_time_s,
               f'must lie in (0, timing.step_period_s - timing.apex_time_s) = (0, {late:g}) '
               f'with swing.landing_height_m > 0')
        _check(z_f + swing.landing_height_m < swing.apex_height_m, 'swing.landing_height_m',
               swing.landing_height_m, f'must be < swing.apex_height_m - the heel-strike ankle '
               f'height ({swing.apex_height_m - z_f:.6g})')
    for name, value in (('hip.liftoff_offset_m', hip.liftoff_offset_m),
                        ('hip.touchdown_offset_m', hip.touchdown_offset_m)):
        # hip.mode zmp does not use the offsets: any positive value is accepted there
        if hip.mode == 'zmp' and not hip.optimize_offsets:
            _check(value > 0.0, name, value, 'must be > 0')
            continue
        _check(0.0 < value < 0.5 * d_s, name, value,
               f'must lie in (0, step.length_m / 2) = (0, {0.5 * d_s:g}) (hip.mode '
               f'{hip.mode})')
    _check(params.step.max_length_m >= d_s, 'step.max_length_m', params.step.max_length_m,
           f'must be >= step.length_m ({d_s:g})')
    _check(hip.max_height_m >= hip.min_height_m, 'hip.max_height_m', hip.max_height_m,
           f'must be >= hip.min_height_m ({hip.min_height_m:g})')
    vias = params.walk.via_velocities
    _check(len(vias) == 8, 'walk.via_velocities', list(vias), 'must have 8 values')
    _validate_terrain(params.terrain)
    offsets: Tuple[str, Any, str] = ('hip.mode', hip.mode, 'zmp') if hip.mode != 'zmp' else (
        'hip.optimize_offsets', hip.optimize_offsets, 'false')
    _check(not params.walk.lateral or offsets[1] in ('zmp', False), *offsets[:2],
           f"must be {offsets[2]} with walk.lateral (the 3D walk's hip x and y follow the ZMP); "
           "walk.lateral:=false plans the paper's hip offsets in the sagittal walk")
    w, margin_y = params.foot.width_m, params.zmp.margin_y_m
    _check(not params.walk.lateral or 2.0 * margin_y < w, 'zmp.margin_y_m', margin_y,
           f'must be < foot.width_m / 2 ({0.5 * w:g}) with walk.lateral')
    if params.zmp.model == 'multibody':
        from .body import shipped_body
        shipped_body().check_params(params)


def _validate_terrain(terrain: Terrain) -> None:
    slopes = terrain.foothold_slopes_rad
    for value in slopes:
        _check(abs(value) < math.pi / 4, 'terrain.foothold_slopes_rad', list(slopes),
               'every slope must lie in (-pi/4, pi/4)')
    boxes = terrain.obstacles_m
    _check(len(boxes) % 3 == 0, 'terrain.obstacles_m', list(boxes),
           'must hold x_start, length, height for each box (a multiple of 3 values)')
    for i in range(0, len(boxes), 3):
        x0, length, height = boxes[i:i + 3]
        _check(x0 >= 0.0 and length > 0.0 and height > 0.0, 'terrain.obstacles_m', list(boxes),
               f'box {i // 3 + 1} needs x_start >= 0, length > 0 and height > 0')


def parse_override(text: str):
    """Parse one ``name:=value`` (ROS syntax, value as YAML) into ``(name, value)``."""
    name, sep, raw = text.partition(':=')
    if not sep or not name.strip():
        raise ParameterError('-p', text, 'must be written name:=value')
    try:
        value = yaml.safe_load(raw) if raw.strip() else ''
    except yaml.YAMLError as exc:
        raise ParameterError(name.strip(), raw, f'is not valid YAML ({exc.problem})') from None
    return name.strip(), value


#: The paper's contact schedule (no overlap), whose support pinches to one edge at each contact
#: change: its walks are planned with the ZMP allowed 5 mm outside, as before the overlap.
PAPER_SCHEDULE = {'timing.contact_overlap_s': 0.0, 'swing.landing_height_m': 0.0,
                  'zmp.min_margin_m': -0.005}
#: Parameters of earlier releases: old name -> (new name, the new value of the old one).
RENAMED = {'zmp.tolerance_m': ('zmp.min_margin_m', lambda value: -value)}


def renamed(values: Mapping[str, Any]) -> dict:
    """Return ``values`` with each :data:`RENAMED` parameter given by its new name."""
    out = dict(values)
    for old, (new, convert) in RENAMED.items():
        if old in out:
            value = out.pop(old)
            if new not in out:
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise ParameterError(old, value, 'must be a number')
                out[new] = convert(value)
    return out


def renamed_notes(values: Mapping[str, Any]) -> list:
    """Return one line per :data:`RENAMED` parameter in ``values``: what it now means."""
    given = renamed({k: v for k, v in values.items() if k in RENAMED})
    return [f'{old} is replaced by {new}: {old} = {values[old]!r} is read as {new} = '
            f'{given[new]!r}' + ('' if new not in values else f' (but {new} is given: '
                                 f'{values[new]!r} holds)')
            for old, (new, _) in RENAMED.items() if old in values]


def read_params_file(path) -> dict:
    """
    Read a ROS params file and return its ``gait_planner`` parameters as dotted names.

    Nested mappings (``timing: {double_support_s: 0.15}``) and dotted keys are both accepted;
    the node section may be ``gait_planner``, ``/gait_planner`` or ``/**``.
    """
    try:
        with open(path, encoding='utf-8') as stream:
            document = yaml.safe_load(stream)
    except OSError as exc:
        raise ParameterError('--params', str(path), f'cannot be read ({exc.strerror})') from None
    except yaml.YAMLError as exc:
        raise ParameterError('--params', str(path), f'is not valid YAML ({exc})') from None
    if not isinstance(document, dict):
        raise ParameterError('--params', str(path), 'must hold a mapping')
    for key in (NODE_NAME, '/' + NODE_NAME, '/**'):
        section = document.get(key)
        if isinstance(section, dict) and isinstance(section.get('ros__parameters'), dict):
            return _flatten(section['ros__parameters'])
    raise ParameterError('--params', str(path),
                         f'must hold {NODE_NAME}: ros__parameters: {{...}}')


def _flatten(mapping, prefix=''):
    flat = {}
    for key, value in mapping.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(_flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def load_params(path=None, overrides=()) -> GaitParams:
    """
    Load parameters from an optional params file and ``name:=value`` overrides.

    The node's own parameters (:data:`NODE_ONLY_SPECS`) in the file are ignored, so the node's
    params file, and the one stored in its bags, load as they are.
    """
    values = read_params_file(path) if path else {}
    values = {name: value for name, value in values.items() if name not in NODE_ONLY}
    values.update(parse_override(text) for text in overrides)
    for note in renamed_notes(values):
        print(f'WARN: {note}', file=sys.stderr)
    return GaitParams.from_mapping(values)
