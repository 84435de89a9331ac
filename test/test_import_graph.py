"""
The module graph of lowthrust_core has no cycle (docs/architecture.md, "Layers").

Every import is read from the source, also those inside functions (a deferred import hides a
cycle from the interpreter, not from a reader): the graph is built with `ast` and searched
for a cycle, and the layers drawn in docs/architecture.md are checked against it.
"""

import ast
import pathlib
import re

PACKAGE = pathlib.Path(__file__).resolve().parent.parent / 'lowthrust_core'
ARCHITECTURE = PACKAGE.parent / 'docs' / 'architecture.md'


def package_imports(path):
    """Return the lowthrust_core modules that the module at `path` imports, anywhere in it."""
    modules = {p.stem for p in PACKAGE.glob('*.py')}
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            relative = node.level == 1 or node.module == 'lowthrust_core'
            if node.level == 1 and node.module:  # from .spec import X
                found.add(node.module.split('.')[0])
            elif relative:  # from . import spec, solver / from lowthrust_core import spec
                found.update(alias.name for alias in node.names if alias.name in modules)
            elif node.module and node.module.startswith('lowthrust_core.'):
                found.add(node.module.split('.')[1])
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith('lowthrust_core.'):
                    found.add(alias.name.split('.')[1])
    found.discard(path.stem)
    return found


def graph():
    """Map each module of lowthrust_core (not the package itself) to those it imports."""
    return {path.stem: package_imports(path) for path in PACKAGE.glob('*.py')
            if path.stem not in ('__init__', '__main__')}


def find_cycle(edges):
    """Return one cycle of the directed graph as a list of nodes, or None."""
    state = {}  # absent: unvisited, 1: on the current path, 2: done
    path = []

    def visit(node):
        state[node] = 1
        path.append(node)
        for after in sorted(edges.get(node, ())):
            if state.get(after) == 1:
                return path[path.index(after):] + [after]
            if after not in state:
                cycle = visit(after)
                if cycle:
                    return cycle
        state[node] = 2
        path.pop()
        return None

    for node in sorted(edges):
        if node not in state:
            cycle = visit(node)
            if cycle:
                return cycle
    return None


def test_the_cycle_finder_finds_a_planted_cycle():
    assert find_cycle({'a': {'b'}, 'b': {'c'}, 'c': {'a'}}) == ['a', 'b', 'c', 'a']
    assert find_cycle({'a': {'b'}, 'b': set(), 'c': {'a', 'b'}}) is None


def test_the_import_reader_sees_deferred_imports(tmp_path):
    module = PACKAGE / 'cli.py'
    assert 'plots' in package_imports(module)  # imported inside a function only


def test_lowthrust_core_has_no_import_cycle():
    cycle = find_cycle(graph())
    assert cycle is None, 'import cycle: ' + ' -> '.join(cycle)


def test_architecture_draws_the_layers_as_they_are():
    """
    Each module imports only modules of lower layers than its own.

    docs/architecture.md, "Layers", lists the layers bottom up, one line each:
    `N. module, module, ...`; every module of the package is on exactly one line.
    """
    text = ARCHITECTURE.read_text()
    section = text.split('## Layers', 1)[1].split('\n## ', 1)[0]
    layer = {}
    for number, names in re.findall(r'^(\d+)\. (.+(?:\n   .+)*)', section, flags=re.M):
        for name in re.findall(r'`(\w+)`', names):
            assert name not in layer, f'{name} is on two lines'
            layer[name] = int(number)
    edges = graph()
    assert set(layer) == set(edges), (
        f'not drawn: {sorted(set(edges) - set(layer))}; '
        f'no such module: {sorted(set(layer) - set(edges))}')
    upward = [(module, imported) for module, imports in edges.items() for imported in imports
              if layer[imported] >= layer[module]]
    assert not upward, f'imports of a layer not below: {upward}'
