"""
The planning core, the offline tool and the bag code work without ROS.

A fresh interpreter with rclpy and every ROS message package made unimportable (a meta path
finder that refuses them, as on a machine without ROS) imports every module under
biped_gait_planner/core, cli, bag and stream (the walk session, streaming and recording: the
node passes its publishers in), plans and samples a walk, and runs ``biped_gait step`` and
``biped_gait walk``. An AST check pins what the core may import: numpy, scipy, numba (the
compiled rigid-body loops), yaml, the standard library and the core itself.
"""

import ast
import json
from pathlib import Path
import subprocess
import sys
import textwrap

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / 'biped_gait_planner'
CORE_ALLOWED = {'numpy', 'scipy', 'numba', 'yaml'}

# Everything a ROS installation provides to Python that the node may use.
BLOCKED = ('rclpy', 'rpyutils', 'rosidl_runtime_py', 'rosidl_parser', 'rosidl_generator_py',
           'rmw', 'rcl_interfaces', 'builtin_interfaces', 'std_msgs', 'std_srvs',
           'sensor_msgs', 'nav_msgs', 'geometry_msgs', 'trajectory_msgs', 'diagnostic_msgs',
           'action_msgs', 'unique_identifier_msgs', 'launch', 'launch_ros',
           'ament_index_python')

SCRIPT = textwrap.dedent("""
    import importlib
    import importlib.abc
    import json
    import pkgutil
    import sys

    BLOCKED = set(sys.argv[1].split(','))
    attempts = []


    class Blocker(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split('.')[0] in BLOCKED:
                attempts.append(name)
                raise ModuleNotFoundError(f'No module named {name!r} (blocked by the test)')
            return None


    sys.meta_path.insert(0, Blocker())
    for name in BLOCKED:
        sys.modules.pop(name, None)
    try:
        import rclpy  # noqa: F401
    except ModuleNotFoundError:
        pass
    else:
        raise SystemExit('the blocker does not work: rclpy imported')
    attempts.clear()

    import biped_gait_planner
    imported = []
    for sub in ('core', 'cli', 'bag', 'stream'):
        pkg = importlib.import_module(f'biped_gait_planner.{sub}')
        imported.append(pkg.__name__)
        for info in pkgutil.walk_packages(pkg.__path__, prefix=pkg.__name__ + '.'):
            importlib.import_module(info.name)
            imported.append(info.name)

    import numpy as np
    from biped_gait_planner.core.params import GaitParams
    from biped_gait_planner.core.planner import plan_walk
    plan = plan_walk(GaitParams().with_overrides({'walk.num_steps': 2}))
    samples = plan.sample(np.linspace(0.0, plan.duration_s, 1001))
    assert np.isfinite(samples.position).all() and np.isfinite(samples.joint_position).all()

    from biped_gait_planner.cli.main import main
    out = sys.argv[2]
    codes = [main(['step', '--out', out + '/step.csv', '--rate', '200']),
             main(['walk', '--out', out + '/walk.csv', '--rate', '100',
                   '-p', 'walk.num_steps:=2'])]
    leaked = sorted(m for m in sys.modules if m.split('.')[0] in BLOCKED)
    print(json.dumps({'imported': imported, 'codes': codes, 'attempts': attempts,
                      'leaked': leaked, 'duration_s': plan.duration_s}))
""")


def test_core_cli_bag_and_stream_run_without_ros(tmp_path):
    result = subprocess.run(
        [sys.executable, '-c', SCRIPT, ','.join(BLOCKED), str(tmp_path)],
        capture_output=True, text=True, timeout=240, cwd=str(tmp_path))
    assert result.returncode == 0, result.stderr[-4000:]
    report = json.loads(result.stdout.strip().splitlines()[-1])
    expected = {'biped_gait_planner.' + '.'.join(p.relative_to(PACKAGE).with_suffix('').parts)
                for sub in ('core', 'cli', 'bag', 'stream')
                for p in (PACKAGE / sub).glob('*.py')}
    expected = {e[:-len('.__init__')] if e.endswith('.__init__') else e for e in expected}
    assert set(report['imported']) == expected
    assert report['codes'] == [0, 0]
    assert report['leaked'] == []
    # Nothing even tried to import ROS on these paths (lazy imports stay lazy).
    assert report['attempts'] == []
    assert report['duration_s'] > 0.0
    for name in ('step.csv', 'walk.csv'):
        lines = (tmp_path / name).read_text().splitlines()
        assert lines[0].startswith('t,') and len(lines) > 10


def _core_modules():
    return sorted((PACKAGE / 'core').glob('*.py'))


@pytest.mark.parametrize('path', _core_modules(), ids=lambda p: p.name)
def test_core_imports_only_numpy_scipy_yaml_stdlib(path):
    tree = ast.parse(path.read_text(encoding='utf-8'), str(path))
    bad = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots = [(alias.name, alias.name.split('.')[0]) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level == 1:
                # from . import x / from .mod import x: the core itself.
                continue
            if node.level > 1:
                bad.append(f'line {node.lineno}: relative import out of the core')
                continue
            roots = [(node.module, node.module.split('.')[0])]
        else:
            continue
        for full, root in roots:
            if root in CORE_ALLOWED or root in sys.stdlib_module_names:
                continue
            if full == 'biped_gait_planner.core' or full.startswith('biped_gait_planner.core.'):
                continue
            bad.append(f'line {node.lineno}: {full}')
    assert not bad, f'{path.name} imports outside numpy/scipy/yaml/stdlib/core: {bad}'


def test_the_ast_check_catches_ros_imports(tmp_path):
    # The check above must fail on the imports it forbids.
    probe = tmp_path / 'probe.py'
    probe.write_text('import os\nimport rclpy\nfrom ..ros import node\n', encoding='utf-8')
    with pytest.raises(AssertionError, match='rclpy'):
        test_core_imports_only_numpy_scipy_yaml_stdlib(probe)
