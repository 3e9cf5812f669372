"""
Verify a recorded walk: re-plan it from the bag's custom data and compare every sample.

It needs two of the custom data that the node writes (the keys of
:mod:`biped_gait_planner.bag.keys`): ``gait_planner.request`` (YAML of ``plan.request``, which
``plan_from_request`` re-plans the identical walk from) and ``gait_planner.walk_start_ns`` (the
stamp of sample 0); with ``gait_planner.rate_hz`` every stamp must also lie on the grid
``start + floor(k * 1e9 / rate)``.  The version and the summary are not needed: bags that carry
them twice (the old recorder's keys too) or only under the old keys verify alike.

What is compared, for every message (``t = (header.stamp - walk_start) * 1e-9``):

- topics named ``.../setpoints`` (sensor_msgs/JointState): ``name`` must equal the re-planned
  walk's ``plan.channels`` (the nine sagittal channels, or fifteen with the lateral ``..._y``
  and the headings ``..._yaw`` of a 3D walk, ``walk.lateral``; a 3D bag recorded before the
  headings, with twelve, of a walk that does not turn, is compared on those); ``position``
  and ``velocity`` against ``plan.sample(t).position`` and ``.velocity``;
- topics named ``.../joint_setpoints``: ``name`` = ``plan.joint_names`` (six joints, or the twelve
  of a 3D walk); ``position``, ``velocity`` and ``effort`` against ``.joint_position``,
  ``.joint_velocity`` and ``.joint_effort`` (a message with an empty ``effort``, as bags
  recorded before the feedforward efforts have, is compared without it);
- topics named ``.../odom`` (nav_msgs/Odometry): ``header.frame_id`` = the walk's
  ``stream.frame_id``, ``child_frame_id`` = ``pelvis``, every stamp a sample of the stream
  grid whose index is a multiple of n, the whole number nearest the rates' ratio
  (:func:`~biped_gait_planner.core.timegrid.odom_every`); the pose and the twist against
  :func:`~biped_gait_planner.core.pelvis.pelvis_odometry` of ``plan.sample(t)`` (the hip
  point pitched by ``hip_pitch``; the hip velocity in the pelvis frame). A stored request
  without ``stream.odom_rate_hz`` (a bag recorded before ``~/odom``) gets the stream's rate;
- topics named ``.../trajectory`` (trajectory_msgs/JointTrajectory): ``header.stamp`` = walk
  start, ``joint_names`` = ``plan.joint_names``, and each point's positions, velocities and
  (when it has them) efforts at its ``time_from_start``.

A stored request without ``walk.lateral`` (a bag recorded before the 3D walk) is re-planned
sagittal, as it was recorded, whatever the parameter's default now is.

Tolerance: a value passes when ``|recorded - expected| <= 1e-9 * (1 + |expected|)`` (SI units,
so 1 nm / 1 nrad / 1 nm/s for values near zero, a relative 1e-9 for large ones).  The stream
samples the plan at the same float times that verify uses, so an honest bag deviates by a few
ulps at most.  Trajectory points carry ``time_from_start`` rounded to 1 ns, so their tolerance
adds ``1e-9 s`` times the value's time derivative (velocity, acceleration).
"""

from dataclasses import dataclass, field

import numpy as np
import yaml

from .errors import BagReadError
from .keys import KEY_RATE, KEY_REQUEST, KEY_WALK_START
from .reader import BagReader
from ..core.timegrid import grid_offset_ns, last_index_at_or_before, rate_fraction

TOLERANCE = 1e-9
TIME_QUANTUM_S = 1e-9
_BLOCK = 20000
#: What a stored request of a release before the 3D walk was planned with.
BEFORE_LATERAL_PARAMS = {'walk.lateral': False}


@dataclass(frozen=True)
class Difference:
    """
    One recorded value and what the re-planned walk expects there.

    Attributes
    ----------
    topic : str
        Topic of the message.
    index : int
        Index of the message on its topic (0-based); for trajectories, of the point.
    stamp_ns : int
        Header stamp of the message.
    t_s : float
        Walk time of the sample.
    channel : str
        Channel (``hip_x``, ``left_knee_pitch``), or ``stamp`` / ``name`` for structure.
    field : str
        ``position``, ``velocity``, ``header.stamp`` or ``name``.
    recorded : object
        The bag's value.
    expected : object
        The plan's value.
    deviation : float
        ``|recorded - expected|`` (inf for structural differences).

    """

    topic: str
    index: int
    stamp_ns: int
    t_s: float
    channel: str
    field: str
    recorded: object
    expected: object
    deviation: float

    def describe(self) -> str:
        """Return the difference in words."""
        return (f'{self.topic} sample {self.index} (stamp {self.stamp_ns} ns, t = '
                f'{self.t_s:.9f} s) {self.channel} {self.field}: recorded {self.recorded!r}, '
                f'expected {self.expected!r} (deviation {self.deviation:.3g})')


@dataclass(frozen=True)
class VerifyResult:
    """
    Outcome of :func:`verify_bag`.

    Attributes
    ----------
    ok : bool
        Every compared value is within tolerance and there was something to compare.
    path : str
        The bag.
    samples_compared : int
        Messages (trajectory: points) compared.
    values_compared : int
        Numbers compared.
    largest_deviation : float
        Largest ``|recorded - expected|`` over all values (0.0 if none).
    largest : Difference or None
        Where the largest deviation is.
    first_difference : Difference or None
        The earliest (by stamp, then topic order) value beyond tolerance.
    differing_values : int
        Values beyond tolerance.
    samples_by_topic : dict
        Messages compared per topic.
    largest_by_topic : dict
        Largest deviation per topic (trajectories deviate more: their times are rounded).
    reason : str or None
        Why the bag fails when no value differs (e.g. nothing to compare).

    """

    ok: bool
    path: str
    samples_compared: int = 0
    values_compared: int = 0
    largest_deviation: float = 0.0
    largest: Difference = None
    first_difference: Difference = None
    differing_values: int = 0
    samples_by_topic: dict = field(default_factory=dict)
    largest_by_topic: dict = field(default_factory=dict)
    reason: str = None

    def describe(self) -> str:
        """Return the verdict in one or two lines, as ``biped_gait verify`` prints it."""
        where = f' at {self.largest.describe()}' if self.largest is not None else ''
        if self.ok:
            return (f'PASS {self.path}: {self.samples_compared} samples ({self.values_compared} '
                    f'values) match the re-planned walk; largest deviation '
                    f'{self.largest_deviation:.3g}{where}')
        if self.first_difference is not None:
            return (f'FAIL {self.path}: {self.differing_values} of {self.values_compared} '
                    f'values differ; first: {self.first_difference.describe()}')
        return f'FAIL {self.path}: {self.reason}'


def _custom(custom, key, required, path):
    if key in custom:
        return custom[key]
    if required:
        raise BagReadError(path, f'custom_data has no {key!r}: not a bag recorded by '
                           'gait_planner (or recorded without its plan)')
    return None


def _load_request(text, path):
    try:
        request = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise BagReadError(path, f'custom_data {KEY_REQUEST!r} is not YAML: {err}') from None
    if not isinstance(request, dict):
        raise BagReadError(path, f'custom_data {KEY_REQUEST!r} is not a mapping')
    params = request.get('params')
    if isinstance(params, dict):
        params = dict(params)
        if 'walk.lateral' not in params:
            params.update(BEFORE_LATERAL_PARAMS)
        # Any stream rate was valid before ~/odom: odom at that rate keeps it so.
        params.setdefault('stream.odom_rate_hz', params.get('stream.rate_hz', 100.0))
        request = dict(request, params=params)
    return request


def _stamp(msg_time):
    return int(msg_time.sec) * 1_000_000_000 + int(msg_time.nanosec)


class _Comparison:
    """Accumulates deviations and the first and largest differences."""

    def __init__(self):
        self.values = 0
        self.samples = {}
        self.largest = 0.0
        self.largest_at = None
        self.first = None
        self.first_key = None
        self.differing = 0
        self.by_topic = {}

    def structural(self, order, diff):
        self.differing += 1
        self._consider_first(order, diff)

    def _consider_first(self, order, diff):
        key = (diff.stamp_ns, order, diff.index)
        if self.first_key is None or key < self.first_key:
            self.first, self.first_key = diff, key

    def compare(self, order, topic, index, stamps, t_s, channels, fieldname, recorded,
                expected, slack):
        """Compare (n, c) arrays; ``slack`` (n, c) adds to the tolerance."""
        recorded = np.asarray(recorded, dtype=float)
        deviation = np.abs(recorded - expected)
        deviation = np.where(np.isnan(deviation), np.inf, deviation)
        limit = TOLERANCE * (1.0 + np.abs(expected)) + slack
        self.values += deviation.size
        if deviation.size == 0:
            return
        flat = int(np.argmax(deviation))
        row, col = divmod(flat, deviation.shape[1])
        self.by_topic[topic] = max(self.by_topic.get(topic, 0.0), float(deviation[row, col]))
        if deviation[row, col] > self.largest or self.largest_at is None:
            self.largest = float(deviation[row, col])
            self.largest_at = Difference(topic, int(index[row]), int(stamps[row]),
                                         float(t_s[row]), channels[col], fieldname,
                                         float(recorded[row, col]), float(expected[row, col]),
                                         float(deviation[row, col]))
        bad = deviation > limit
        count = int(bad.sum())
        if count:
            self.differing += count
            rows = np.nonzero(bad.any(axis=1))[0]
            row = int(rows[0])
            col = int(np.nonzero(bad[row])[0][0])
            self._consider_first(order, Difference(
                topic, int(index[row]), int(stamps[row]), float(t_s[row]), channels[col],
                fieldname, float(recorded[row, col]), float(expected[row, col]),
                float(deviation[row, col])))


def verify_bag(path) -> VerifyResult:
    """
    Re-plan the walk of a bag and compare every recorded sample with the plan.

    Parameters
    ----------
    path : str or os.PathLike
        A closed bag recorded by the ``gait_planner`` node.

    Returns
    -------
    VerifyResult
        ``ok`` is False when a value differs (see ``first_difference``) or nothing could be
        compared (see ``reason``).  Nothing is printed.

    Raises
    ------
    BagReadError
        If the bag cannot be read or lacks the custom data of a recorded walk, or its plan
        cannot be re-planned.

    """
    from ..core.errors import ParameterError, PlanningError
    from ..core.planner import plan_from_request

    with BagReader(path) as bag:
        custom = bag.custom_data
        folder = bag.path
        request = _load_request(_custom(custom, KEY_REQUEST, True, folder), folder)
        try:
            start_ns = int(_custom(custom, KEY_WALK_START, True, folder))
        except ValueError:
            raise BagReadError(folder, f'custom_data {KEY_WALK_START!r} is not an integer') \
                from None
        rate_text = _custom(custom, KEY_RATE, False, folder)
        rate = None
        if rate_text is not None:
            try:
                rate = rate_fraction(float(rate_text))
            except (ValueError, OverflowError, ZeroDivisionError):
                raise BagReadError(folder, f'custom_data {KEY_RATE!r} = {rate_text!r} is not '
                                   'a rate') from None
            if rate <= 0:
                raise BagReadError(folder, f'custom_data {KEY_RATE!r} = {rate_text!r}: must '
                                   'be > 0')
        try:
            plan = plan_from_request(request)
        except (ParameterError, PlanningError, KeyError, TypeError, ValueError) as err:
            raise BagReadError(folder, f'cannot re-plan the stored request: {err}') from None
        channels, joint_names = tuple(plan.channels), tuple(plan.joint_names)

        streams = {}
        trajectories, odometries = [], []
        order = {}
        for name, meta in bag.topics.items():
            base = name.rsplit('/', 1)[-1]
            if base == 'setpoints' and meta.msgtype == 'sensor_msgs/msg/JointState':
                streams[name] = ('cartesian', channels)
            elif base == 'joint_setpoints' and meta.msgtype == 'sensor_msgs/msg/JointState':
                streams[name] = ('joint', joint_names)
            elif base == 'odom' and meta.msgtype == 'nav_msgs/msg/Odometry':
                odometries.append(name)
            elif base == 'trajectory' and meta.msgtype == 'trajectory_msgs/msg/JointTrajectory':
                trajectories.append(name)
        for i, name in enumerate(sorted(streams, key=lambda n: streams[n][0]) + odometries
                                 + trajectories):
            order[name] = i

        cmp = _Comparison()
        checkers = {name: _StreamChecker(cmp, order[name], name, *streams[name], plan, start_ns,
                                         rate)
                    for name in streams}
        checkers.update({name: _OdometryChecker(cmp, order[name], name, plan, start_ns, rate)
                         for name in odometries})
        traj_msgs = {name: [] for name in trajectories}
        for topic, _, msg in bag.messages(topics=set(checkers) | set(trajectories)):
            if topic in checkers:
                checkers[topic].add(msg)
            else:
                traj_msgs[topic].append(msg)
        for checker in checkers.values():
            checker.flush()

    for topic, msgs in traj_msgs.items():
        _compare_trajectories(cmp, order[topic], topic, msgs, plan, start_ns, joint_names)

    samples = sum(cmp.samples.values())
    reason = None
    if not streams:
        reason = 'the bag has no .../setpoints or .../joint_setpoints JointState topic'
    elif samples == 0:
        reason = 'the bag has no setpoint samples to compare'
    ok = cmp.differing == 0 and reason is None
    return VerifyResult(ok=ok, path=str(folder), samples_compared=samples,
                        values_compared=cmp.values, largest_deviation=cmp.largest,
                        largest=cmp.largest_at, first_difference=cmp.first,
                        differing_values=cmp.differing, samples_by_topic=dict(cmp.samples),
                        largest_by_topic=dict(cmp.by_topic), reason=reason)


def _check_grid(cmp: '_Comparison', order: int, topic: str, index: np.ndarray,
                stamps: np.ndarray, start_ns: int, rate, every: int = 1) -> np.ndarray:
    """
    Count the stamps off the stream grid (sample indices not multiples of ``every``).

    Returns the walk times of the stamps (s). Without a rate (older bags) nothing is checked.
    """
    offsets = stamps - np.int64(start_ns)
    if rate is not None:
        k = last_index_at_or_before(offsets, rate)
        k = k - k % every   # the grid point of this topic at or before the stamp
        grid = grid_offset_ns(k, rate)
        off_grid = (grid != offsets) | (offsets < 0)
        for row in np.nonzero(off_grid)[0][:1]:
            cmp.structural(order, Difference(
                topic, int(index[row]), int(stamps[row]), float(offsets[row]) * 1e-9,
                'stamp', 'header.stamp', int(stamps[row]), int(start_ns + max(int(grid[row]), 0)),
                float(abs(offsets[row] - grid[row]))))
        cmp.differing += int(off_grid.sum()) - int(off_grid.any())
    return offsets * 1e-9


class _StreamChecker:
    """Compares the JointState messages of one topic, block by block (bounded memory)."""

    def __init__(self, cmp, order, topic, kind, channels, plan, start_ns, rate):
        self.cmp, self.order, self.topic, self.kind = cmp, order, topic, kind
        self.channels, self.plan, self.start_ns, self.rate = channels, plan, start_ns, rate
        self.names = list(channels)
        from ..core.walk import LEGACY_CHANNEL_NAMES   # bags of the first release verify too
        from ..core.lateral import YAW_CHANNELS
        self.yaw = list(YAW_CHANNELS)
        self.legacy = LEGACY_CHANNEL_NAMES if kind == 'cartesian' else {}
        self.width = len(channels)
        self.count = 0
        cmp.samples[topic] = 0
        self._clear()

    def _clear(self):
        self.index, self.stamps, self.positions, self.velocities = [], [], [], []
        self.efforts = []

    def add(self, msg):
        i = self.count
        self.count += 1
        self.cmp.samples[self.topic] = self.count
        stamp = _stamp(msg.header.stamp)
        t_s = (stamp - self.start_ns) * 1e-9
        names = [self.legacy.get(n, n) for n in msg.name]
        if names != self.names and self.kind == 'cartesian' and not i and \
                names == self.names[:-3] and self.names[-3:] == self.yaw and \
                not self.plan.request.get('goal_yaw_rad'):
            # A 3D bag recorded before the headings: twelve channels, facing +x throughout.
            self.names, self.channels, self.width = names, tuple(names), len(names)
        if names != self.names:
            self.cmp.structural(self.order, Difference(self.topic, i, stamp, t_s, 'name', 'name',
                                                       names, self.names, np.inf))
            return
        efforts = len(msg.effort)
        if len(msg.position) != self.width or len(msg.velocity) != self.width or \
                efforts not in (0, self.width) or (efforts and self.kind == 'cartesian'):
            self.cmp.structural(self.order, Difference(
                self.topic, i, stamp, t_s, 'position/velocity/effort', 'length',
                (len(msg.position), len(msg.velocity), efforts),
                (self.width, self.width, self.width if self.kind == 'joint' else 0), np.inf))
            return
        self.index.append(i)
        self.stamps.append(stamp)
        self.positions.append(msg.position)
        self.velocities.append(msg.velocity)
        self.efforts.append(msg.effort if efforts else [np.nan] * self.width)
        if len(self.index) >= _BLOCK:
            self.flush()

    def flush(self):
        if not self.index:
            return
        cmp, order, topic, width = self.cmp, self.order, self.topic, self.width
        index = np.array(self.index)
        stamps = np.array(self.stamps, dtype=np.int64)
        positions = np.array(self.positions, dtype=float).reshape(-1, width)
        velocities = np.array(self.velocities, dtype=float).reshape(-1, width)
        efforts = np.array(self.efforts, dtype=float).reshape(-1, width)
        self._clear()
        t_s = _check_grid(cmp, order, topic, index, stamps, self.start_ns, self.rate)
        pos_key, vel_key = ('position', 'velocity') if self.kind == 'cartesian' else \
            ('joint_position', 'joint_velocity')
        samples = self.plan.sample(t_s)
        zero = np.zeros_like(positions)
        cmp.compare(order, topic, index, stamps, t_s, self.channels, 'position', positions,
                    getattr(samples, pos_key)[:, :width], zero)
        cmp.compare(order, topic, index, stamps, t_s, self.channels, 'velocity', velocities,
                    getattr(samples, vel_key)[:, :width], zero)
        rows = ~np.isnan(efforts[:, 0])   # recorded with efforts (the joints, since SPEC 16)
        if rows.any():
            cmp.compare(order, topic, index[rows], stamps[rows], t_s[rows], self.channels,
                        'effort', efforts[rows], samples.joint_effort[rows], zero[rows])


class _OdometryChecker:
    """Compares the nav_msgs/Odometry messages of one topic with the re-planned pelvis."""

    POSE = ('position.x', 'position.y', 'position.z', 'orientation.x', 'orientation.y',
            'orientation.z', 'orientation.w')
    TWIST = ('linear.x', 'linear.y', 'linear.z', 'angular.x', 'angular.y', 'angular.z')

    def __init__(self, cmp: '_Comparison', order: int, topic: str, plan, start_ns: int,
                 rate) -> None:
        from ..core.pelvis import hip_columns
        from ..core.timegrid import odom_every
        self.cmp, self.order, self.topic, self.plan = cmp, order, topic, plan
        self.start_ns, self.rate = start_ns, rate
        stream = plan.params.stream
        self.frames = (stream.frame_id, 'pelvis')
        self.every = odom_every(stream.rate_hz, stream.odom_rate_hz)
        self.columns = hip_columns(plan.channels)
        self.count = 0
        cmp.samples[topic] = 0
        self.index, self.stamps, self.values = [], [], []

    def add(self, msg) -> None:
        i = self.count
        self.count += 1
        self.cmp.samples[self.topic] = self.count
        stamp = _stamp(msg.header.stamp)
        frames = (msg.header.frame_id, msg.child_frame_id)
        if frames != self.frames:
            self.cmp.structural(self.order, Difference(
                self.topic, i, stamp, (stamp - self.start_ns) * 1e-9, 'frames',
                'header.frame_id/child_frame_id', frames, self.frames, np.inf))
            return
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        v, w = msg.twist.twist.linear, msg.twist.twist.angular
        self.index.append(i)
        self.stamps.append(stamp)
        self.values.append((p.x, p.y, p.z, q.x, q.y, q.z, q.w, v.x, v.y, v.z, w.x, w.y, w.z))
        if len(self.index) >= _BLOCK:
            self.flush()

    def flush(self) -> None:
        if not self.index:
            return
        from ..core.pelvis import pelvis_odometry
        index = np.array(self.index)
        stamps = np.array(self.stamps, dtype=np.int64)
        values = np.array(self.values, dtype=float).reshape(-1, 13)
        self.index, self.stamps, self.values = [], [], []
        t_s = _check_grid(self.cmp, self.order, self.topic, index, stamps, self.start_ns,
                          self.rate, self.every)
        s = self.plan.sample(t_s)
        pose, twist = pelvis_odometry(s.position.T, s.velocity.T, self.columns, trig=np)
        zero = np.zeros((len(index), 7))
        for names, got, expected in ((self.POSE, values[:, :7], pose),
                                     (self.TWIST, values[:, 7:], twist)):
            expected = np.stack(np.broadcast_arrays(*expected), axis=1)
            self.cmp.compare(self.order, self.topic, index, stamps, t_s, names,
                             'pose' if names is self.POSE else 'twist', got, expected,
                             zero[:, :len(names)])


def _compare_trajectories(cmp, order, topic, msgs, plan, start_ns, joint_names):
    points = 0
    for msg in msgs:
        stamp = _stamp(msg.header.stamp)
        if stamp != start_ns:
            cmp.structural(order, Difference(topic, 0, stamp, 0.0, 'stamp', 'header.stamp',
                                             stamp, start_ns, float(abs(stamp - start_ns))))
        if list(msg.joint_names) != list(joint_names):
            cmp.structural(order, Difference(topic, 0, stamp, 0.0, 'name', 'joint_names',
                                             list(msg.joint_names), list(joint_names), np.inf))
            continue
        good = [p for p in msg.points
                if len(p.positions) == len(joint_names) and len(p.velocities) == len(joint_names)]
        if len(good) != len(msg.points):
            cmp.structural(order, Difference(topic, 0, stamp, 0.0, 'points', 'length',
                                             len(msg.points) - len(good), 0, np.inf))
        if not good:
            continue
        t_s = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in good])
        index = np.arange(len(good))
        stamps = np.full(len(good), stamp, dtype=np.int64)
        s = plan.sample(t_s)
        with_effort = [k for k, p in enumerate(good) if len(p.effort) == len(joint_names)]
        if with_effort:
            rows = np.array(with_effort)
            # The effort's rate over the 1 ns rounding of time_from_start: a central difference.
            rate = np.abs(plan.sample(t_s[rows] + 1e-6).joint_effort
                          - plan.sample(t_s[rows] - 1e-6).joint_effort) / 2e-6
            cmp.compare(order, topic, index[rows], stamps[rows], t_s[rows], joint_names,
                        'effort', np.array([good[k].effort for k in with_effort]),
                        s.joint_effort[rows], 2.0 * TIME_QUANTUM_S * rate)
        cmp.compare(order, topic, index, stamps, t_s, joint_names, 'position',
                    np.array([p.positions for p in good]), s.joint_position,
                    TIME_QUANTUM_S * np.abs(s.joint_velocity))
        cmp.compare(order, topic, index, stamps, t_s, joint_names, 'velocity',
                    np.array([p.velocities for p in good]), s.joint_velocity,
                    TIME_QUANTUM_S * np.abs(s.joint_acceleration))
        points += len(good)
    cmp.samples[topic] = points
