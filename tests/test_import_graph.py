"""The package's import graph: layers that import only downward, and no circle.

Every import counts, those inside functions too: a lazy import that climbs a layer is
still an arrow up. The layers, lowest first, are the picture in docs/architecture.md.
"""
import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "handreach"

# (module prefix, layer); a module belongs to its longest matching prefix
LAYERS = [
    ("handreach._version", 0), ("handreach.errors", 0),
    ("handreach.core", 1),
    ("handreach.config", 2), ("handreach.runtime", 2),
    ("handreach.model", 3),
    ("handreach.analysis", 4),
    ("handreach.learning", 5),
    ("handreach.rl", 6),
    ("handreach.gradient", 7),
    ("handreach.reachers", 8), ("handreach.learners", 8.5),
    ("handreach.human", 9),
    ("handreach.outputs", 10),
    ("handreach.experiment", 11),
    ("handreach.api", 12),
    ("handreach.commands", 13),
    ("handreach.cli", 14), ("handreach.__main__", 15),
    ("handreach", 16),
]


def layer_of(module: str) -> tuple[str, int]:
    for prefix, rank in sorted(LAYERS, key=lambda item: -len(item[0])):
        if module == prefix or module.startswith(prefix + "."):
            return prefix, rank
    raise AssertionError(f"{module} is in no layer: add it to LAYERS and docs/architecture.md")


def modules() -> dict:
    """Module name -> (file, whether it is a package)."""
    found = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        found[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return found


def import_graph() -> dict:
    """Module -> the handreach modules it imports (at top level or inside a function)."""
    known = modules()
    graph = {}
    for name, (path, is_package) in known.items():
        package = name.split(".") if is_package else name.split(".")[:-1]
        targets = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = ".".join(package[:len(package) - node.level + 1] + ([node.module] if node.module else []))
                else:
                    base = node.module or ""
                for alias in node.names:   # `from pkg import submodule` imports the submodule
                    targets.add(f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base)
            elif isinstance(node, ast.Import):
                targets.update(alias.name for alias in node.names)
        graph[name] = sorted(t for t in targets if t in known and t != name)
    return graph


def test_every_module_is_in_a_layer():
    for name in modules():
        layer_of(name)


def test_no_import_climbs_a_layer():
    climbing = []
    for name, targets in import_graph().items():
        prefix, rank = layer_of(name)
        for target in targets:
            target_prefix, target_rank = layer_of(target)
            # a package may import its own modules; across layers, only downward
            if target_prefix != prefix and target_rank >= rank:
                climbing.append(f"{name} -> {target}")
    assert not climbing, "imports that climb a layer:\n" + "\n".join(climbing)


def test_no_import_cycle():
    graph = import_graph()
    state, stack, cycles = {}, [], []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for target in graph[node]:
            if state.get(target) == "open":
                cycles.append(stack[stack.index(target):] + [target])
            elif target not in state:
                visit(target)
        stack.pop()
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node)
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


@pytest.mark.parametrize("rank", [1])
def test_the_core_imports_no_layer_above_it(rank):
    # the compiled core stands alone: no config, no plotting, no CLI
    for name, targets in import_graph().items():
        if layer_of(name)[1] == rank:
            assert all(layer_of(t)[1] <= rank for t in targets), name
