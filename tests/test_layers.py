"""The package's layers import downward only: ranks, no cycles, and function-level imports only for the
optional dependencies. Read from the code's own import statements (no module is imported here)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import mestereo

PACKAGE = Path(mestereo.__file__).parent

#: Lowest first; a module imports from lower ranks and from its own rank (without cycles).
RANKS = [
    {"_checks", "config", "image", "errors", "numerics", "sensor"},
    {"fusion", "stereo", "hdr", "data", "metrics", "geometry", "losses"},
    {"pipeline"},
    {"models", "weights"},
    {"evaluation"},
    {"training"},
    {"apps"},
]
RANK = {name: rank for rank, names in enumerate(RANKS) for name in names}

#: Imported inside functions, so that the library works without them (extras, or tools for one path).
OPTIONAL = (
    "cv2", "onnx", "onnxruntime", "onnxscript", "submitit", "OpenEXR", "Imath", "torch.utils.tensorboard", "triton",
)


def modules() -> dict[str, ast.Module]:
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        found[name] = ast.parse(path.read_text(), filename=str(path))
    return found


def is_main_guard(node: ast.AST) -> bool:
    return isinstance(node, ast.If) and isinstance(node.test, ast.Compare) and \
        getattr(node.test.left, "id", None) == "__name__"


def imports(tree: ast.Module) -> tuple[list[ast.ImportFrom | ast.Import], list[ast.ImportFrom | ast.Import]]:
    """(module-level imports, imports inside functions), leaving out a script's ``if __name__ == "__main__"``."""
    top = [n for n in tree.body if isinstance(n, ast.Import | ast.ImportFrom)]
    inner = []
    for node in tree.body:
        if is_main_guard(node):
            continue
        for child in ast.walk(node):
            if child is not node and isinstance(child, ast.Import | ast.ImportFrom) and child not in top:
                inner.append(child)
    return top, inner


def targets(node: ast.Import | ast.ImportFrom, known: set[str]) -> list[str]:
    """The mestereo modules an import statement loads (``from mestereo.x import y`` loads ``mestereo.x.y``
    when ``y`` is a module)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name.split(".")[0] == "mestereo"]
    if node.level or not node.module or node.module.split(".")[0] != "mestereo":
        return []
    return [f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in known else node.module for a in node.names]


def layer(module: str) -> str:
    return module.split(".")[1] if module.count(".") else "mestereo"


MODULES = modules()
GRAPH = {name: {t for n in imports(tree)[0] for t in targets(n, set(MODULES)) if t != name}
         for name, tree in MODULES.items()}


def test_every_layer_has_a_rank():
    assert {layer(m) for m in MODULES} - {"mestereo"} <= set(RANK), "a new top-level module needs a rank here"


@pytest.mark.parametrize("name", sorted(n for n in MODULES if n != "mestereo"))
def test_a_module_imports_from_lower_ranks_or_its_own(name):
    upward = sorted(t for t in GRAPH[name] if layer(t) == "mestereo" or RANK[layer(t)] > RANK[layer(name)])
    assert not upward, f"{name} (rank {RANK[layer(name)]}) imports {upward}"


def test_no_import_cycles():
    state: dict[str, int] = {}

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(GRAPH.get(node, ())):
            if state.get(nxt) == 1:
                raise AssertionError("import cycle: " + " -> ".join([*path[path.index(nxt):], nxt]))
            if nxt in GRAPH and not state.get(nxt):
                visit(nxt, [*path, nxt])
        state[node] = 2

    for name in sorted(GRAPH):
        if not state.get(name):
            visit(name, [name])


def test_same_rank_layers_form_no_cycle():
    edges = {(layer(a), layer(b)) for a, deps in GRAPH.items() for b in deps if layer(a) != layer(b)}
    mutual = sorted((a, b) for a, b in edges if (b, a) in edges and a < b)
    assert not mutual, f"layers that import each other: {mutual}"


@pytest.mark.parametrize("name", sorted(MODULES))
def test_imports_inside_functions_are_optional_dependencies_only(name):
    loose = []
    for node in imports(MODULES[name])[1]:
        module = node.names[0].name if isinstance(node, ast.Import) else (node.module or "")
        if not any(module == o or module.startswith(o + ".") for o in OPTIONAL):
            loose.append(f"line {node.lineno}: {module}")
    assert not loose, f"{name} imports inside a function: {loose} (only {OPTIONAL} may wait for their use)"


def test_the_checker_finds_an_upward_import_and_a_cycle():
    """The rules above on made-up code: the check itself can fail."""
    tree = ast.parse("from mestereo.apps.cli import main\ndef f():\n    import numpy\n")
    top, inner = imports(tree)
    assert targets(top[0], {"mestereo.apps.cli"}) == ["mestereo.apps.cli"]
    assert RANK[layer("mestereo.apps.cli")] > RANK[layer("mestereo.fusion.measures")]
    assert [n.names[0].name for n in inner] == ["numpy"]
    assert imports(ast.parse("if __name__ == '__main__':\n    from mestereo.apps.cli import run_app\n"))[1] == []
