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
LAYERS = [("errors", "conventions", "kinematics", "files", "io", "progress", "plot",
           "validation", "lazy"),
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


def _calls(path: pathlib.Path, name: str) -> list:
    """Lines of ``path`` that call a function or method called ``name``."""
    tree = ast.parse(path.read_text())
    return [node.lineno for node in ast.walk(tree) if isinstance(node, ast.Call) and (
        getattr(node.func, "attr", None) == name or getattr(node.func, "id", None) == name)]


def test_every_class_with_a_transfer_matrix_is_a_linear_system():
    """One interface (issue 21): a class that offers ``transfer_matrix`` implements
    :class:`hexlin.engines.system.LinearSystem`, whatever its layer.

    One exception stays: :class:`hexlin.design.metrics.Batch`, the chunk of designs a
    user's metric function receives. Its documented contract (the user metrics written
    against it) is raw arrays: ``transfer_matrix(f)`` an ``(N, n_f, 6, 6)`` array and
    ``high_frequency_limit`` an attribute, not the interface's method; the design models
    themselves (:class:`hexlin.design.batch.DesignModel`) are LinearSystems."""
    import importlib
    import inspect

    from hexlin.engines.system import LinearSystem

    outside = []
    for name in sorted(_modules()):
        if name.endswith("__main__"):
            continue
        module = importlib.import_module(name)
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if cls.__module__ != name or "transfer_matrix" not in vars(cls):
                continue
            if not issubclass(cls, LinearSystem) and f"{name}.{cls.__name__}" not in (
                    "hexlin.design.metrics.Batch",):
                outside.append(f"{name}.{cls.__name__}")
    assert not outside, "classes with transfer_matrix that are not a LinearSystem: " + (
        ", ".join(outside))


def test_only_the_engines_diagonalise_into_a_modal_form():
    """One modal form (issue 21): the non-symmetric eigendecomposition with vectors
    (``eig``) that a modal form is built from happens in ``hexlin.engines`` only;
    elsewhere the analyses ask the engines for it. (Symmetric ``eigh`` of a structure's
    ``K, M`` and eigenvalues alone are not modal forms.)"""
    found = [f"{name}:{line}" for name, path in sorted(_modules().items())
             if not name.startswith("hexlin.engines") for line in _calls(path, "eig")]
    assert not found, "eig outside hexlin.engines: " + ", ".join(found)
