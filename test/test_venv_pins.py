"""
The venv is reproducible: constraints.txt pins exactly what the running venv has installed.

``python -m pip freeze --all`` of the interpreter that runs the tests (``-I``: the venv's own
site-packages, not a PYTHONPATH that sourcing a ROS workspace adds) is compared with
constraints.txt, names after PEP 503 normalisation (lowercase, runs of ``-_.`` to ``-``):
every installed distribution except pip and biped_gait_planner itself is pinned there with
``==`` at its installed version, and every pin is installed at that version. A package that
a new dependency pulls in (websockets, from mujoco-studio) fails here until it is pinned
(``make constraints``, or the one line by hand).
"""

from pathlib import Path
import re
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONSTRAINTS = ROOT / 'constraints.txt'
#: Installed but not pins: the installer itself and the package under test (editable).
NOT_PINNED = {'pip', 'biped-gait-planner'}
PIN = re.compile(r'^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;#]+)$')
EDITABLE_NAME = re.compile(r'\(([A-Za-z0-9][A-Za-z0-9._-]*)==[^)]*\)')
#: The project installed editable from a clone with a remote: ``-e git+URL@SHA#egg=NAME``.
EGG_NAME = re.compile(r'#egg=([A-Za-z0-9_.-]+)')


def normalize(name: str) -> str:
    """Return a distribution name after PEP 503: lowercase, runs of ``-_.`` as one ``-``."""
    return re.sub(r'[-_.]+', '-', name).lower()


def parse_pins(lines, where: str):
    """
    Return ``{normalised name: (name, version)}`` of ``name==version`` lines, and the rest.

    Parameters
    ----------
    lines : iterable of str
        Lines of constraints.txt or of ``pip freeze``.
    where : str
        What the lines are, for the messages.

    Returns
    -------
    tuple
        The pins, and messages about lines that are no exact pin (a URL, an editable install,
        a range) or name a distribution twice. Comments and blank lines are skipped; an
        editable line whose comment or ``#egg=`` names ``NOT_PINNED`` (the project) is
        skipped too.

    """
    pins, problems, previous = {}, [], ''
    for line in (raw.strip() for raw in lines):
        if not line or line.startswith('#'):
            previous = line
            continue
        match = PIN.match(line)
        if match is None:
            editable = (EDITABLE_NAME.search(previous) or EGG_NAME.search(line)
                        if line.startswith('-e ') else None)
            if editable is None or normalize(editable.group(1)) not in NOT_PINNED:
                problems.append(f'{where}: {line!r} is not an exact pin name==version')
        else:
            name, version = match.groups()
            key = normalize(name)
            if key in pins:
                problems.append(f'{where}: {name} appears twice ({pins[key][1]}, {version})')
            pins[key] = (name, version)
        previous = line
    return pins, problems


def compare(installed: dict, pinned: dict) -> list:
    """
    Return the mismatches between the venv and constraints.txt, one line each, by name.

    Parameters
    ----------
    installed : dict
        ``parse_pins`` of ``pip freeze --all``.
    pinned : dict
        ``parse_pins`` of constraints.txt.

    Returns
    -------
    list of str
        Installed but not pinned, pinned at another version, pinned but not installed.

    """
    problems = []
    for key in sorted(set(installed) | set(pinned)):
        if key in NOT_PINNED:
            continue
        have, want = installed.get(key), pinned.get(key)
        if want is None:
            problems.append(f'{have[0]}: installed {have[1]}, not pinned in constraints.txt')
        elif have is None:
            problems.append(f'{want[0]}: pinned {want[1]}, not installed')
        elif have[1] != want[1]:
            problems.append(f'{have[0]}: installed {have[1]}, pinned {want[1]}')
    return problems


def test_compare_names_every_kind_of_mismatch():
    installed, bad = parse_pins([
        '# Editable Git install with no remote (biped_gait_planner==0.2.0)', '-e /work/main',
        'pip==23.2.1', 'ruamel.yaml==0.19.1', 'PyYAML==6.0.4', 'websockets==17.4',
        'numpy==2.4.6'], 'freeze')
    pinned, bad2 = parse_pins(['# pins', 'pyyaml==6.0.4', 'Ruamel__YAML==0.19.1',
                               'numpy==2.4.5', 'rclpy==7.1.5'], 'constraints')
    assert bad == bad2 == []
    assert compare(installed, pinned) == [
        'numpy: installed 2.4.6, pinned 2.4.5', 'rclpy: pinned 7.1.5, not installed',
        'websockets: installed 17.4, not pinned in constraints.txt']
    _, bad = parse_pins(['scipy>=1.0', '-e /elsewhere', 'x @ file:///x.whl'], 'constraints')
    assert len(bad) == 3 and all('not an exact pin' in text for text in bad)


def test_constraints_pin_exactly_what_the_venv_has_installed():
    if sys.prefix == sys.base_prefix:
        pytest.skip(f'{sys.executable} is not a venv: constraints.txt pins the venv of '
                    'make venv')
    freeze = subprocess.run([sys.executable, '-I', '-m', 'pip', 'freeze', '--all',
                             '--disable-pip-version-check'], capture_output=True, text=True,
                            timeout=120, check=True).stdout
    installed, bad_freeze = parse_pins(freeze.splitlines(), 'pip freeze --all')
    pinned, bad_pins = parse_pins(CONSTRAINTS.read_text(encoding='utf-8').splitlines(),
                                  'constraints.txt')
    assert 'numpy' in installed and 'numpy' in pinned, freeze
    problems = bad_freeze + bad_pins + compare(installed, pinned)
    assert not problems, (f'{sys.prefix} and constraints.txt differ ({len(problems)}); '
                          'pin the installed versions (make constraints re-pins a fresh '
                          'venv):\n' + '\n'.join(problems))
