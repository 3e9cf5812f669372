"""
Reliability helpers (issue 5): node processes, fast service calls, stream checks.

Used by the ``test_reliability_*.py`` modules, ``bench/bench_reliability.py``,
``bench/bench_node.py`` and ``bench/soak.py``.
"""

import os
from pathlib import Path
import subprocess
import sys
import threading
import time

import numpy as np
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters

from .node import Client, stamp_ns, start_node, stop_node, wait_for

NODE = '/gait_planner'
__all__ = ['Client', 'Hog', 'NODE', 'param_msg', 'Services', 'rss_mb', 'stamp_ns', 'start_node',
           'stamp_gaps', 'stop_node', 'wait_for', 'wait_streaming']


def param_msg(name, value, kind=None):
    """
    Return an rcl_interfaces/Parameter for ``value``.

    ``kind`` forces the ROS type: 'bool', 'int', 'float', 'str', 'float_list', 'int_list',
    'str_list', 'not_set'; by default it follows the Python type of ``value``.
    """
    if kind is None:
        if isinstance(value, bool):
            kind = 'bool'
        elif isinstance(value, int):
            kind = 'int'
        elif isinstance(value, float):
            kind = 'float'
        elif isinstance(value, str):
            kind = 'str'
        elif value is None:
            kind = 'not_set'
        elif all(isinstance(v, float) for v in value):
            kind = 'float_list'
        elif all(isinstance(v, int) and not isinstance(v, bool) for v in value):
            kind = 'int_list'
        else:
            kind = 'str_list'
    v = ParameterValue()
    if kind == 'bool':
        v.type, v.bool_value = ParameterType.PARAMETER_BOOL, bool(value)
    elif kind == 'int':
        v.type, v.integer_value = ParameterType.PARAMETER_INTEGER, int(value)
    elif kind == 'float':
        v.type, v.double_value = ParameterType.PARAMETER_DOUBLE, float(value)
    elif kind == 'str':
        v.type, v.string_value = ParameterType.PARAMETER_STRING, str(value)
    elif kind == 'float_list':
        v.type, v.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, [
            float(x) for x in value]
    elif kind == 'int_list':
        v.type, v.integer_array_value = ParameterType.PARAMETER_INTEGER_ARRAY, [
            int(x) for x in value]
    elif kind == 'str_list':
        v.type, v.string_array_value = ParameterType.PARAMETER_STRING_ARRAY, [
            str(x) for x in value]
    else:
        v.type = ParameterType.PARAMETER_NOT_SET
    return ParameterMsg(name=name, value=v)


def value_of(msg_value):
    """Return the Python value of an rcl_interfaces/ParameterValue (arrays as lists)."""
    t = msg_value.type
    return {
        ParameterType.PARAMETER_BOOL: lambda: msg_value.bool_value,
        ParameterType.PARAMETER_INTEGER: lambda: msg_value.integer_value,
        ParameterType.PARAMETER_DOUBLE: lambda: msg_value.double_value,
        ParameterType.PARAMETER_STRING: lambda: msg_value.string_value,
        ParameterType.PARAMETER_DOUBLE_ARRAY: lambda: list(msg_value.double_array_value),
        ParameterType.PARAMETER_INTEGER_ARRAY: lambda: list(msg_value.integer_array_value),
        ParameterType.PARAMETER_STRING_ARRAY: lambda: list(msg_value.string_array_value),
    }.get(t, lambda: None)()


class Services:
    """Persistent service clients of one node (no discovery per call), usable from threads."""

    def __init__(self, client, node=NODE):
        self.client = client
        self.node = node
        self._clients = {}

    def _get(self, srv_type, name):
        return self.client.service_client(srv_type, f'{self.node}/{name}', kept=self._clients)

    def call(self, srv_type, name, request, timeout=20.0):
        """Call and return ``(response, seconds)``; raise TimeoutError after ``timeout``."""
        cli = self._get(srv_type, name)
        done = threading.Event()
        t0 = time.perf_counter()
        future = cli.call_async(request)
        future.add_done_callback(lambda _: done.set())
        if not done.wait(timeout):
            cli.remove_pending_request(future)
            raise TimeoutError(f'service {name} did not answer within {timeout} s')
        return future.result(), time.perf_counter() - t0

    def set_parameter(self, name, value):
        """Set one parameter through SetParameters; assert that the node accepted it."""
        res, _ = self.call(SetParameters, 'set_parameters',
                           SetParameters.Request(parameters=[param_msg(name, value)]))
        assert res.results[0].successful, res.results[0].reason


class Hog:
    """Keep every core busy with bounded busy loops in other processes (they end by themselves)."""

    def __init__(self, seconds, processes=None):
        n = processes or os.cpu_count() or 2
        code = (f'import time\nend = time.time() + {float(seconds)}\n'
                'while time.time() < end: pass\n')
        self.procs = [subprocess.Popen([sys.executable, '-S', '-c', code]) for _ in range(n)]

    def stop(self):
        """Stop the hog processes now."""
        for p in self.procs:
            if p.poll() is None:
                p.kill()
            p.wait()


def rss_mb(pid):
    """Return the resident set size of a process in MB (VmRSS of /proc/PID/status)."""
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError(f'no VmRSS for {pid}')


def stamp_gaps(msgs, period_ns):
    """Return (skipped, duplicates_or_backwards) of consecutive stamps on a fixed grid."""
    return grid_gaps([stamp_ns(m) for m in msgs], period_ns)


def grid_gaps(stamps, period_ns):
    """Return (skipped, duplicates_or_backwards) of consecutive stamps (ns) on a fixed grid."""
    d = np.diff(np.asarray(stamps, dtype=np.int64))
    skipped = int(np.sum(np.maximum(np.rint(d / period_ns).astype(np.int64) - 1, 0)))
    return skipped, int(np.sum(d <= 0))


def wait_streaming(client, box, count, timeout, proc, log):
    """Wait until ``box`` holds ``count`` messages; fail with the node log otherwise."""
    if not wait_for(lambda: len(box) >= count, timeout):
        if proc.poll() is None:
            proc.kill()
        raise AssertionError('node did not stream: ' + Path(log).read_text()[-3000:])
