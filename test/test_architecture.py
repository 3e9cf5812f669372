"""
The package's shape: no module imports itself through others, and no file is too long.

Every module of ``biped_gait_planner/`` is parsed with ``ast``; every import statement counts,
also one inside a function (it only delays the circle). An edge goes from a module to each
module of the package it names (``from . import x`` names the module ``x`` when there is
one). The graph must have no cycle, and no file more than MAX_LINES lines.
"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / 'biped_gait_planner'
MAX_LINES = 600
#: Files allowed over MAX_LINES (none since issue 12); the list only shrinks: a file under the
#: limit fails below.
LONG_FILES_ALLOWED = set()
#: The node only wires: its own budget.
NODE_MAX_LINES = 400
#: The floors, lowest first: a module may import its own floor and those below it, never one
#: above (a parameter runs from ros/ down to core/ and back up as messages only in ros/).
FLOORS = ('core', 'bag', 'stream', 'ros', 'cli')
SIDE = {'sim': 'core', 'paramdoc': 'core', 'threadnames': 'core', '__init__': 'core'}


def _module_name(path: Path, package: Path) -> str:
    parts = (package.name,) + path.relative_to(package).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def import_graph(package: Path) -> dict:
    """
    Return the package's import graph: module name -> names of the package modules it imports.

    Parameters
    ----------
    package : pathlib.Path
        The package folder (its name is the top-level module name).

    Returns
    -------
    dict
        Every module of the package (a package by its own name) to the set of package modules
        named by any import statement in it, at any depth.

    """
    files = {_module_name(p, package): p for p in sorted(package.rglob('*.py'))}
    graph = {}
    for name, path in files.items():
        is_package = path.name == '__init__.py'
        here = name if is_package else name.rpartition('.')[0]
        targets = set()
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'), str(path))):
            if isinstance(node, ast.Import):
                targets.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = here.rsplit('.', node.level - 1)[0] if node.level > 1 else here
                    module = f'{base}.{node.module}' if node.module else base
                else:
                    module = node.module
                for alias in node.names:
                    sub = f'{module}.{alias.name}'
                    targets.add(sub if sub in files else module)
        graph[name] = {t for t in targets if t in files and t != name}
    return graph


def find_cycle(graph: dict):
    """
    Return one cycle of ``graph`` as a list of nodes (first == last), or None.

    Parameters
    ----------
    graph : dict
        Node -> set of the nodes it points to.

    Returns
    -------
    list or None
        The nodes of a cycle in order, the first repeated at the end; None when there is none.

    """
    done, path = set(), []
    on_path = {}

    def visit(node):
        on_path[node] = len(path)
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt in on_path:
                return path[on_path[nxt]:] + [nxt]
            if nxt not in done:
                cycle = visit(nxt)
                if cycle:
                    return cycle
        path.pop()
        del on_path[node]
        done.add(node)
        return None

    for start in sorted(graph):
        if start not in done:
            cycle = visit(start)
            if cycle:
                return cycle
    return None


def test_no_module_imports_itself_through_others():
    graph = import_graph(PACKAGE)
    assert 'biped_gait_planner.core.params' in graph   # the walk found the modules
    cycle = find_cycle(graph)
    assert cycle is None, 'import circle: ' + ' -> '.join(cycle)


def test_the_cycle_check_sees_imports_inside_functions(tmp_path):
    package = tmp_path / 'pkg'
    package.mkdir()
    (package / '__init__.py').write_text('')
    (package / 'a.py').write_text('from . import b\n')
    (package / 'b.py').write_text('def f():\n    from .c import g\n    return g\n')
    (package / 'c.py').write_text('import os\n\n\ndef g():\n    from pkg.a import b\n')
    graph = import_graph(package)
    assert graph['pkg.a'] == {'pkg.b'} and graph['pkg.b'] == {'pkg.c'}
    assert find_cycle(graph) == ['pkg.a', 'pkg.b', 'pkg.c', 'pkg.a']
    (package / 'c.py').write_text('from .. import os\n')
    assert find_cycle(import_graph(package)) is None


def _line_counts():
    return {p.relative_to(PACKAGE).as_posix(): len(p.read_text(encoding='utf-8').splitlines())
            for p in sorted(PACKAGE.rglob('*.py'))}


def test_no_file_of_the_package_is_longer_than_the_limit():
    counts = _line_counts()
    over = {name: n for name, n in counts.items() if n > MAX_LINES}
    assert set(over) <= LONG_FILES_ALLOWED, f'over {MAX_LINES} lines: {over}'


def test_the_long_files_allowed_are_still_long():
    # A file split below the limit leaves the allow-list (empty since issue 12): take it out.
    counts = _line_counts()
    short = [name for name in LONG_FILES_ALLOWED if counts.get(name, 0) <= MAX_LINES]
    assert not short, f'no longer over {MAX_LINES} lines: {short}'


def _floor(module):
    part = module.split('.')[1] if '.' in module else '__init__'
    return FLOORS.index(SIDE.get(part, part)) if SIDE.get(part, part) in FLOORS else None


def test_imports_run_down_the_floors():
    graph = import_graph(PACKAGE)
    up = sorted(f'{a} -> {b}' for a, targets in graph.items() for b in targets
                if _floor(a) is not None and _floor(b) is not None and _floor(b) > _floor(a))
    assert not up, f'imports climbing a floor ({" < ".join(FLOORS)}): {up}'


def test_the_floor_check_sees_a_climb():
    assert _floor('biped_gait_planner.core.walk') < _floor('biped_gait_planner.stream.session')
    assert _floor('biped_gait_planner.sim.simulate') == _floor('biped_gait_planner.core.walk')
    assert _floor('biped_gait_planner.ros.node') < _floor('biped_gait_planner.cli.main')


def test_the_node_only_wires():
    assert _line_counts()['ros/node.py'] <= NODE_MAX_LINES
