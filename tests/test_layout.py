"""The package's layout: one-way imports, no cycles, a lazy top level, a complete public API.

Layers, lowest first (a module may import only its own layer and those below it, even
inside a function):

0. ``errors``, ``conventions``, ``kinematics``, ``files``, ``plot`` (names, units,
   kinematics, atomic output files, figures: they import nothing else of hexlin, so
   every result object may carry a ``.plot()``);
1. ``description`` (what the user describes), ``results`` (what analyses hand back:
   frequency responses, modes);
2. ``symbolic`` (SymPy derivations and code generation);
3. ``engines`` (the numeric linear models);
4. ``mobility``, ``timedomain``, ``studies``, ``design``, ``budget`` (analyses);
5. ``cli`` and the ``python -m`` runners (front ends);
6. ``hexlin`` itself (the lazy public API).
"""

import ast
import pathlib
import subprocess
import sys

import hexlin

PACKAGE = pathlib.Path(hexlin.__file__).parent
LAYERS = [("errors", "conventions", "kinematics", "files", "io", "progress", "plot"),
          ("description", "results"), ("symbolic",), ("engines",),
          ("mobility", "timedomain", "studies", "design", "budget", "structure", "correlate",
           "campbell"),
          ("cli", "bode", "plateau")]


def _modules():
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = ("hexlin",) + path.relative_to(PACKAGE).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _is_type_checking(node) -> bool:
    return isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)


def _imports(name: str, path: pathlib.Path, modules) -> set:
    """hexlin modules imported anywhere in the file (functions included), except in an
    ``if TYPE_CHECKING:`` block."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    tree = ast.parse(path.read_text())
    skip = {id(n) for block in ast.walk(tree) if _is_type_checking(block)
            for n in ast.walk(block)}
    found = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        targets = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                parts = parts[:len(parts) - node.level + 1]
                base = ".".join(parts + ([node.module] if node.module else []))
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        for target in targets:
            while target and target not in modules:
                target = target.rpartition(".")[0]
            if target and target != name and not name.startswith(target + "."):
                found.add(target)
    return found


def _layer(name: str) -> int:
    parts = name.split(".")
    if name == "hexlin":
        return len(LAYERS)
    if parts[-1] == "__main__":
        return len(LAYERS) - 1
    for level, tops in enumerate(LAYERS):
        if parts[1] in tops:
            return level
    raise AssertionError(f"{name}: not in any layer; add it to LAYERS in {__file__}")


def _graph():
    modules = _modules()
    return {name: _imports(name, path, modules) for name, path in modules.items()}


def test_no_import_goes_up_a_layer():
    wrong = [f"{a} (layer {_layer(a)}) imports {b} (layer {_layer(b)})"
             for a, targets in _graph().items() for b in targets
             if b != "hexlin" and _layer(b) > _layer(a)]
    assert not wrong, "\n".join(wrong)


def test_no_import_cycle():
    graph = {a: {b for b in targets if b != "hexlin"} for a, targets in _graph().items()}
    state, stack, cycles = {}, [], []

    def visit(u):
        state[u] = 1
        stack.append(u)
        for v in sorted(graph[u]):
            if state.get(v) == 1:
                cycles.append(" -> ".join(stack[stack.index(v):] + [v]))
            elif v not in state:
                visit(v)
        stack.pop()
        state[u] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module)
    assert not cycles, "\n".join(cycles)


def test_the_checker_sees_an_upward_import_inside_a_function(tmp_path):
    """The walk above must catch the kind of import it exists for."""
    path = tmp_path / "engines.py"
    path.write_text("def f():\n    from .cli import bode\n")
    assert _imports("hexlin.engines", path, {"hexlin.engines", "hexlin.cli", "hexlin"}) == {
        "hexlin.cli"}


def test_import_hexlin_stays_lazy():
    code = ("import sys, hexlin; heavy = [m for m in ('sympy', 'scipy', 'matplotlib', "
            "'control') if m in sys.modules]; print(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=PACKAGE.parent)
    assert out.stdout.strip() == "", f"import hexlin loaded {out.stdout.strip()}"


def test_public_api_is_listed_and_resolves():
    for name in ("preset", "load_model", "linearize", "LinearModel", "FrequencyResponse",
                 "Modes", "JointStiffness", "validate", "Manipulator", "ModelError"):
        assert name in hexlin.__all__ and name in dir(hexlin)
    for name in hexlin.__all__:
        assert getattr(hexlin, name).__doc__, name
