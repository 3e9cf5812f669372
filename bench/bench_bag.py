"""
Benchmark of the bag area: recorder throughput, CPU cost of recording at 1 kHz, recovery speed.

``run()`` returns flat figures with their units in the names (the ``bench/run.py`` convention).
Messages are sensor_msgs/JointState CDR bytes packed by
:class:`~biped_gait_planner.bag.convert.JointStateTemplate`, as the node packs, publishes and
records them for the default walk (3D, ``walk.lateral``): twelve Cartesian channels on
``setpoints``, twelve joints on ``joint_setpoints`` (position and velocity).

Run: ``.venv/bin/python bench/bench_bag.py`` (prints JSON) or ``bench/run.py --only bag``.
"""

import os
import resource
import signal
import tempfile
import threading
import time

from biped_gait_planner.bag.convert import JointStateTemplate
from biped_gait_planner.bag.qos import QosSpec
from biped_gait_planner.bag.recorder import BagRecorder
from biped_gait_planner.bag.recover import recover_bag
from biped_gait_planner.core.lateral import channels_3d
from biped_gait_planner.core.legs3d import JOINT_NAMES_3D
from biped_gait_planner.core.params import STORAGES
from biped_gait_planner.core.walk import CARTESIAN_CHANNELS
import numpy as np

_TOPICS = ('/gait_planner/setpoints', '/gait_planner/joint_setpoints')
_CHANNELS = (channels_3d(CARTESIAN_CHANNELS), JOINT_NAMES_3D)


def _factory():
    """Return ``make(i, k, stamp_ns)``: the bytes of sample ``k`` on ``_TOPICS[i]``."""
    templates = [JointStateTemplate('odom', names) for names in _CHANNELS]

    def make(i, k, stamp_ns):
        template = templates[i]
        n = len(template.names)
        return template.pack(stamp_ns, [k * 1e-3] * n, [0.5] * n)  # as the node's _emit
    return make


def _cpu_s():
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def measure_throughput(directory, count=20000, storage='mcap'):
    """Enqueue ``count`` JointStates at once; return figures of the end-to-end write."""
    make = _factory()
    msgs = [make(0, k, k * 1_000_000) for k in range(count)]
    rec = BagRecorder(directory, storage=storage, max_queue=count + 1)
    rec.add_topic(_TOPICS[0], 'sensor_msgs/msg/JointState', QosSpec())
    start = time.perf_counter()
    for k, msg in enumerate(msgs):
        rec.write(_TOPICS[0], k * 1_000_000, msg)
    enqueued = time.perf_counter()
    info = rec.close()
    elapsed = time.perf_counter() - start
    return {
        f'record_{storage}_throughput_msgs_per_s': count / elapsed,
        f'record_{storage}_write_call_us': 1e6 * (enqueued - start) / count,
        f'record_{storage}_dropped': info.dropped,
        f'record_{storage}_bytes_per_msg': info.bytes_written / max(count, 1),
    }, rec.path


def _stream(seconds, rate_hz, recorder):
    """Run a deadline loop that packs two JointStates per tick (as the node does)."""
    make = _factory()
    period = int(1e9 / rate_hz)
    ticks = int(seconds * rate_hz)
    late = np.empty(ticks)
    cpu0 = _cpu_s()
    start = time.monotonic_ns() + 10_000_000
    for k in range(ticks):
        deadline = start + k * period
        delay = deadline - time.monotonic_ns()
        if delay > 0:
            time.sleep(delay / 1e9)
        late[k] = (time.monotonic_ns() - deadline) / 1e6
        for i, topic in enumerate(_TOPICS):
            data = make(i, k, deadline)
            if recorder is not None:
                recorder.write(topic, deadline, data)
    info = recorder.close() if recorder is not None else None
    return _cpu_s() - cpu0, late, info


def measure_cpu_overhead(directory, seconds=5.0, rate_hz=1000.0):
    """Return the extra CPU of recording two streams at ``rate_hz`` (ratio to not recording)."""
    cpu_plain, late_plain, _ = _stream(seconds, rate_hz, None)
    rec = BagRecorder(directory)
    for topic in _TOPICS:
        rec.add_topic(topic, 'sensor_msgs/msg/JointState', QosSpec())
    cpu_rec, late_rec, info = _stream(seconds, rate_hz, rec)
    return {
        'recorder_1000hz_cpu_s_per_s_plain': cpu_plain / seconds,
        'recorder_1000hz_cpu_s_per_s_recording': cpu_rec / seconds,
        'recorder_1000hz_cpu_overhead_ratio': (cpu_rec - cpu_plain) / max(cpu_plain, 1e-9),
        'recorder_1000hz_cpu_core_fraction': (cpu_rec - cpu_plain) / seconds,
        'recorder_1000hz_dropped': info.dropped,
        'recorder_1000hz_messages': info.message_count,
        'recorder_1000hz_p99_late_ms_plain': float(np.percentile(late_plain, 99)),
        'recorder_1000hz_p99_late_ms_recording': float(np.percentile(late_rec, 99)),
    }


def measure_recovery(directory, seconds=2.0):
    """Record for ``seconds`` in a child process, SIGKILL it, recover; return the figures."""
    pid = os.fork()
    if pid == 0:  # pragma: no cover - child
        try:
            rec = BagRecorder(directory)
            for topic in _TOPICS:
                rec.add_topic(topic, 'sensor_msgs/msg/JointState', QosSpec())
            _stream(3600.0, 1000.0, rec)
        finally:
            os._exit(0)
    time.sleep(seconds)
    os.kill(pid, signal.SIGKILL)
    os.waitpid(pid, 0)
    (bag,) = [p for p in os.scandir(directory) if p.is_dir()]
    start = time.perf_counter()
    result = recover_bag(bag.path)
    elapsed = time.perf_counter() - start
    return {
        'recover_after_sigkill_messages': result.recovered,
        'recover_after_sigkill_record_s': seconds,
        'recover_msgs_per_s': result.recovered / max(elapsed, 1e-9),
    }


def run() -> dict:
    """Run every bag benchmark (about 20 s) and return the figures."""
    figures = {}
    with tempfile.TemporaryDirectory(prefix='biped_gait_bench_bag_') as tmp:
        measure_throughput(os.path.join(tmp, 'warm-up'), count=500)  # imports, code caches
        for storage in STORAGES:
            values, _ = measure_throughput(os.path.join(tmp, 'throughput'), storage=storage)
            figures.update(values)
        figures.update(measure_cpu_overhead(os.path.join(tmp, 'cpu')))
        recovery = os.path.join(tmp, 'recovery')
        os.makedirs(recovery)
        # fork() with threads alive is unsafe: only the main thread may run here.
        if threading.active_count() == 1:
            figures.update(measure_recovery(recovery))
    return figures


if __name__ == '__main__':
    import json
    print(json.dumps(run(), indent=2))
