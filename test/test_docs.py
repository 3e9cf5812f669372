"""
Tests of the documentation: README.md and docs/*.md say what the code does, and their commands run.

The rule for fenced blocks, applied to README.md and every docs/*.md:

- a ```bash, ```sh or ```python block runs as written, from the repository root, with a
  timeout, after ``make venv`` (``.venv``), with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and
  a random ``ROS_DOMAIN_ID``; a shell block runs under ``bash -e -o pipefail`` (every command
  must succeed), a Python block with the venv's Python; the blocks of one file run in order
  (a later block may read what an earlier one wrote under /tmp); ``/tmp/`` in a block stands
  for the test's own temporary folder (two suites at once must not share /tmp/biped_bags);
- unless its first line is ``# not run by the docs test: <reason>`` (it needs ros2cli, a ROS
  installation or a running node, runs until Ctrl-C, or takes minutes); such a Python block is
  still compiled;
- ```console and ```text blocks are transcripts and diagrams: never run.

No document refers outside the repository (``../shared``, the specification's sections), every
relative link resolves to a file of the repository (and a ``#anchor`` to a heading of it),
commands use ``.venv/bin/biped_gait`` (not a bare ``biped_gait``, which is not on PATH), the
README stays within 150 lines, the parameter table of docs/node.md is the one generated from
the code (``make docs``), and ``make help`` names every target of the Makefile.
"""

from pathlib import Path
import re
import subprocess
import sys

from biped_gait_planner.paramdoc import BEGIN, END, parameter_table
import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / 'README.md'] + sorted((ROOT / 'docs').glob('*.md'))
SKIP = '# not run by the docs test:'
RUN_LANGS = {'bash': 'sh', 'sh': 'sh', 'shell': 'sh', 'python': 'python'}
BLOCK_TIMEOUT_S = 120
FENCE = re.compile(r'^```(\S*)\s*$')


def fenced_blocks(path):
    """Return (language, first line number, text) of every fenced block of a Markdown file."""
    blocks, lang, start, lines = [], None, 0, []
    for number, line in enumerate(path.read_text(encoding='utf-8').splitlines(), 1):
        match = FENCE.match(line)
        if lang is None and match:
            lang, start, lines = match.group(1) or 'text', number + 1, []
        elif lang is not None and line.strip() == '```':
            blocks.append((lang, start, '\n'.join(lines) + '\n'))
            lang = None
        elif lang is not None:
            lines.append(line)
    assert lang is None, f'{path.name}: a fenced block opened at line {start} is not closed'
    return blocks


def _name(path):
    return str(path.relative_to(ROOT))


def test_every_block_has_a_known_kind():
    """Each fence says what it is, so the rule above decides whether it runs."""
    for path in DOCS:
        for lang, line, _ in fenced_blocks(path):
            assert lang in set(RUN_LANGS) | {'console', 'text', 'yaml'}, (
                f'{_name(path)}:{line}: fence language {lang!r}: use bash/sh/python (run) or '
                'console/text (not run)')


@pytest.mark.parametrize('path', DOCS, ids=_name)
def test_blocks_run_as_written(path, ros_env, tmp_path):
    """Every runnable shell and Python block of the file exits 0 (see the module docstring)."""
    python = ROOT / '.venv' / 'bin' / 'python'
    python = python if python.exists() else Path(sys.executable)
    ran = 0
    for lang, line, text in fenced_blocks(path):
        kind = RUN_LANGS.get(lang)
        if kind is None:
            continue
        where = f'{_name(path)}:{line}'
        text = text.replace('/tmp/', f'{tmp_path}/')
        if text.startswith(SKIP):
            if kind == 'python':
                compile(text, where, 'exec')
            continue
        if kind == 'sh':
            argv = ['bash', '-e', '-o', 'pipefail', '-c', text]
        else:
            script = tmp_path / f'block_{line}.py'
            script.write_text(text, encoding='utf-8')
            argv = [str(python), str(script)]
        try:
            done = subprocess.run(argv, cwd=ROOT, env=ros_env, capture_output=True, text=True,
                                  timeout=BLOCK_TIMEOUT_S)
        except subprocess.TimeoutExpired as exc:
            pytest.fail(f'{where}: the {lang} block ran longer than {BLOCK_TIMEOUT_S} s; make '
                        f'it faster or mark it "{SKIP} <reason>"\n{exc.stdout}\n{exc.stderr}')
        assert done.returncode == 0, (
            f'{where}: the {lang} block exited {done.returncode}\n--- block\n{text}'
            f'--- stdout\n{done.stdout[-3000:]}\n--- stderr\n{done.stderr[-3000:]}')
        ran += 1
    if path.name in ('README.md', 'bags.md', 'cli.md'):
        assert ran > 0, f'{_name(path)}: no block ran'


def test_commands_use_the_venv_path():
    """``biped_gait`` and ``gait_planner`` are not on PATH: commands say ``.venv/bin/...``."""
    bare = re.compile(r'^(?:\$ )?(?:timeout [^.]*)?(biped_gait|gait_planner)\b')
    for path in DOCS:
        for lang, line, text in fenced_blocks(path):
            if lang not in ('bash', 'sh', 'console'):
                continue
            for offset, command in enumerate(text.splitlines()):
                if lang == 'console' and not command.startswith('$ '):
                    continue  # output, not a command
                assert not bare.match(command.strip()), (
                    f'{_name(path)}:{line + offset}: {command.strip()!r}: write '
                    '.venv/bin/biped_gait (or .venv/bin/gait_planner)')


def _slug(heading):
    """Return the anchor GitHub gives a Markdown heading."""
    text = re.sub(r'[^\w\- ]', '', heading.strip().lower())
    return text.replace(' ', '-')


def _anchors(path):
    text = path.read_text(encoding='utf-8')
    return {_slug(m.group(1)) for m in re.finditer(r'^#+ (.+)$', text, re.MULTILINE)}


def test_nothing_refers_outside_the_repository():
    """No ``../shared``, no 'SPEC n'; every relative link names a file of the repository."""
    link = re.compile(r'\]\(([^)\s]+)\)')
    for path in DOCS:
        text = path.read_text(encoding='utf-8')
        for pattern in (r'\.\./shared', r'\bSPEC\b', r'SPEC\.md', r'\bissue \d+'):
            match = re.search(pattern, text)
            assert match is None, (
                f'{_name(path)}: {match.group(0)!r} refers outside the repository; restate '
                'what is needed')
        for target in link.findall(text):
            if re.match(r'[a-z]+:', target):
                continue  # http:, https:, mailto:
            file_part, _, anchor = target.partition('#')
            resolved = (path.parent / file_part).resolve() if file_part else path
            assert resolved.is_relative_to(ROOT) and resolved.exists(), (
                f'{_name(path)}: link {target!r} does not resolve to a file of the repository')
            if anchor and resolved.suffix == '.md':
                assert anchor in _anchors(resolved), (
                    f'{_name(path)}: link {target!r}: no heading #{anchor} in {resolved.name}')


def test_readme_is_short():
    """The README is the quick start (<= 150 lines); the rest lives in docs/."""
    lines = (ROOT / 'README.md').read_text(encoding='utf-8').splitlines()
    assert len(lines) <= 150, f'README.md has {len(lines)} lines; move details into docs/'


def test_parameter_table_is_generated_from_the_code():
    """docs/node.md holds exactly the table made from PARAMETER_SPECS and NODE_ONLY_SPECS."""
    text = (ROOT / 'docs' / 'node.md').read_text(encoding='utf-8')
    assert BEGIN in text and END in text, 'docs/node.md lost the parameter table markers'
    assert parameter_table() in text, (
        'the parameter table of docs/node.md is out of date: run `make docs` (or '
        '.venv/bin/python -m biped_gait_planner.paramdoc docs/node.md) and commit the result')


def test_parameter_table_names_every_parameter():
    """Each parameter of the core and of the node is a row, with the rules the validator has."""
    from biped_gait_planner.core.params import PARAMETER_SPECS
    from biped_gait_planner.core.params import NODE_ONLY_SPECS
    table = parameter_table()
    for name in [s.name for s in PARAMETER_SPECS] + list(NODE_ONLY_SPECS):
        assert f'| `{name}` |' in table, name
    assert '| `stream.rate_hz` | - | `100.0` | Hz | >= 1 and <= 1000 |' in table
    assert '| `foot.toe_off_angle_rad` | q_b | `0.5` | rad | >= 0 and < 1.5708 |' in table


def test_paramdoc_check_mode(tmp_path):
    """``--check`` exits 1 on a stale table and names ``make docs``; a rewrite fixes it."""
    from biped_gait_planner import paramdoc
    stale = tmp_path / 'node.md'
    stale.write_text(f'intro\n\n{BEGIN}\n| old |\n{END}\n\nafter\n', encoding='utf-8')
    assert paramdoc.main([str(stale), '--check']) == 1
    assert paramdoc.main([str(stale)]) == 0
    assert paramdoc.main([str(stale), '--check']) == 0
    text = stale.read_text(encoding='utf-8')
    assert text.startswith('intro\n\n') and text.endswith('\nafter\n') and '| old |' not in text


def _makefile_targets():
    text = (ROOT / 'Makefile').read_text(encoding='utf-8')
    targets = set()
    for line in text.splitlines():
        if line.startswith('.PHONY:'):
            targets.update(line.split(':', 1)[1].split())
        match = re.match(r'^([A-Za-z][\w-]*)\s*:(?!=)', line)
        if match:
            targets.add(match.group(1))
    return targets


def test_make_help_lists_every_target():
    """Each .PHONY target and each named rule of the Makefile appears in ``make help``."""
    done = subprocess.run(['make', '--no-print-directory', '-C', str(ROOT), 'help'],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    listed = set(re.findall(r'^make (\S+)', done.stdout, re.MULTILINE))
    targets = _makefile_targets()
    assert {'venv', 'run', 'test', 'pytest', 'soak', 'clean', 'docs'} <= targets
    missing = sorted(targets - listed)
    assert not missing, f'make help does not list: {missing}\n{done.stdout}'
