"""
The planning core type-checks: mypy over biped_gait_planner/core, --strict where it is due.

``python -m mypy`` (the venv's, pinned in requirements.txt) runs with the ``[mypy]`` sections
of setup.cfg (numpy's own types; scipy and yaml, which ship none, as Any) and a cache under
pytest's tmp_path, so the tree gets no .mypy_cache. Two runs: every module of the core with
mypy's default checks, then STRICT_MODULES with ``--strict`` (the modules they import are
read but not reported: ``--follow-imports=silent``; a call from a strict module to one of
their unannotated functions still fails). mypy's output is printed when a run fails.
"""

from pathlib import Path
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / 'biped_gait_planner' / 'core'
CONFIG = ROOT / 'setup.cfg'
#: Modules held to ``mypy --strict`` (those the issue that added this test wrote).
STRICT_MODULES = ('footsteps.py', 'terrain.py', 'turns.py', 'frame.py', 'boundary.py',
                  'strides.py', 'velocity.py', 'detour.py', 'assembly.py')


def run_mypy(cache_dir: Path, *args: str) -> subprocess.CompletedProcess:
    """Return the finished ``python -m mypy`` with setup.cfg, ``cache_dir`` and ``args``."""
    command = [sys.executable, '-m', 'mypy', '--config-file', str(CONFIG), '--cache-dir',
               str(cache_dir), '--no-color-output', *args]
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
    print(' '.join(command))
    print(result.stdout, result.stderr, sep='\n')
    return result


@pytest.mark.parametrize('strict', [False, True], ids=['core', 'strict'])
def test_core_passes_mypy(tmp_path, strict):
    if strict:
        files = [str(CORE / name) for name in STRICT_MODULES]
        result = run_mypy(tmp_path / 'cache', '--strict', '--follow-imports=silent', *files)
    else:
        files = sorted(str(path) for path in CORE.rglob('*.py'))
        result = run_mypy(tmp_path / 'cache', str(CORE))
    assert 'No module named mypy' not in result.stderr, 'mypy is not installed: make venv'
    assert result.returncode == 0, (
        f'mypy{" --strict" if strict else ""} found errors in biped_gait_planner/core '
        f'(exit {result.returncode}):\n{result.stdout}{result.stderr}')
    # Every module was checked: the summary counts them.
    assert f'Success: no issues found in {len(files)} source files' in result.stdout, \
        result.stdout


def test_strict_modules_exist():
    missing = [name for name in STRICT_MODULES if not (CORE / name).is_file()]
    assert not missing, f'STRICT_MODULES names no module of biped_gait_planner/core: {missing}'
