"""Code generation: the symbolic link equations turned into fast numeric functions.

Kept apart from the derivation (:mod:`hexlin.symbolic.links`) and from the engines and
the integrator that call it. Everything is built once per process (``functools.cache``)
with common-subexpression elimination; the functions are vectorised over links.

Two back ends, one symbolic source:

- **numpy** (always available): ``lambdify`` with ``cse``, vectorised over links.
- **compiled** (:func:`compiled`, optional ``pip install "hexlin[fast]"``): the same
  cse'd expressions printed as scalar Python by SymPy's code printer, put into one
  module with the loop kernels of :mod:`hexlin.symbolic._kernels` and
  :mod:`~hexlin.symbolic._kernels_compliant` (the whole right-hand side for one state)
  and compiled by numba (``njit(cache=True)``, machine code cached beside the module).
  numba was chosen over C through SymPy's C printer because it needs no compiler on
  the user's machine (wheels on PyPI for every platform), caches its machine code
  itself, calls back-to-back from Python at about a microsecond, and compiles the very
  same Python source that runs uncompiled, so the kernels have one source whatever the
  back end. ``HEXLIN_NUMBA=0`` (or numba
  missing) selects the numpy back end.

The generated source of both back ends is kept in the derivation cache on disk
(:mod:`hexlin.symbolic.cache`), so a second process (a pool worker, the next run)
neither derives nor lambdifies again.
"""

from __future__ import annotations

import functools
import importlib.util
import inspect
import os
import pathlib
import re
import sys
import types
from types import SimpleNamespace

import numpy as np

from . import cache

#: The loop kernels, in the order they enter the generated module (see :func:`_kernel_text`).
_KERNELS = tuple(pathlib.Path(__file__).with_name(name)
                 for name in ("_kernels.py", "_kernels_compliant.py"))


@functools.cache
def _numpy_namespace() -> dict:
    """The names numpy code from ``lambdify(..., modules="numpy")`` runs with.

    lambdify's own namespace is numpy's and numpy.linalg's public names (its printer
    writes them: ``sqrt``, ``sin``, ...) and a few of its own. It is rebuilt here
    without importing SymPy, so that a process whose derivations are all in the cache
    never imports it (0.3 s of every pool worker's and command line's start). A test
    checks that every name the generated sources use is the object lambdify gives.
    """
    import builtins
    # lambdify's "numpy" module: import numpy; from numpy import *; from numpy.linalg import *
    namespace = {name: getattr(np, name) for name in np.__all__ if hasattr(np, name)}
    namespace.update({name: getattr(np.linalg, name) for name in np.linalg.__all__
                      if hasattr(np.linalg, name)})
    namespace.update(numpy=np, I=1j, Heaviside=np.heaviside, builtins=builtins, range=range)
    return namespace


def _lambdify_source(args, exprs, cse) -> str:
    import sympy as sp
    return inspect.getsource(sp.lambdify(args, exprs, modules="numpy", cse=cse))


def _from_source(source: str):
    namespace = dict(_numpy_namespace())
    exec(compile(source, "<hexlin-generated>", "exec"), namespace)  # noqa: S102 (our own code)
    return namespace["_lambdifygenerated"]


def _vectorised_from(spec):
    """The function of a :func:`_vectorised_spec`: every output packed by one array op.

    The generated source returns the entries that depend on a symbol; with the
    arguments broadcast to one shape first (one ``np.broadcast_arrays`` call) each of them
    is an array of that shape, so a single assignment stacks them all into the output,
    beside the constant entries filled in once.
    """
    raw = _from_source(spec["source"])
    shapes = [tuple(s) for s in spec["shapes"]]
    varying = np.array(spec["varying"], dtype=int)
    constant = np.array(spec["constant"], dtype=float)
    fixed = np.setdiff1d(np.arange(len(constant)), varying)
    sizes = [rows * cols for rows, cols in shapes]
    bounds = np.cumsum([0, *sizes])

    def evaluate(*values):
        values = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in values))
        shape = values[0].shape if values else ()
        out = np.empty((len(constant), *shape))
        out[fixed] = constant[fixed].reshape(-1, *(1,) * len(shape))
        if len(varying):
            entries = raw(*values)
            try:
                out[varying] = entries
            except ValueError:  # an entry numerically constant after all: broadcast it
                out[varying] = np.broadcast_arrays(*entries, np.empty(shape))[:-1]
        return [out[bounds[k]:bounds[k + 1]].reshape(*shapes[k], *shape)
                for k in range(len(shapes))]

    return evaluate


def _vectorised_spec(args, matrices) -> dict:
    """Source and layout of :func:`vectorised`: only the entries with a free symbol are
    generated code; the others are stored as numbers (0 in ``constant`` at a generated
    entry)."""
    flat = [entry for m in matrices for entry in m]
    varying = [k for k, entry in enumerate(flat) if entry.free_symbols]
    constant = [0.0 if entry.free_symbols else float(entry) for entry in flat]
    return {"source": _lambdify_source(args, [flat[k] for k in varying], True),
            "shapes": [list(m.shape) for m in matrices], "varying": varying,
            "constant": constant}


def vectorised(args, matrices):
    """lambdify a list of matrices into one function of arrays (cse, broadcasting).

    Parameters
    ----------
    args : sequence of sympy.Symbol
        The arguments of the function, in order.
    matrices : sequence of sympy.Matrix
        The expressions.

    Returns
    -------
    callable
        ``f(*values)`` -> list of arrays of shape ``matrix.shape + broadcast shape``.
    """
    return _vectorised_from(_vectorised_spec(args, matrices))


def _tag(bc: str) -> str:
    return bc.replace("-", "_")


@functools.cache
def numeric(bc: str) -> SimpleNamespace:
    """Fast numeric functions of the linearised generic link ``bc`` (built once).

    Returns
    -------
    types.SimpleNamespace
        ``linear(*params)`` -> ``[mass, damping, stiffness, wrench_q, wrench_v,
        wrench_a]``, each with the matrix indices first and the link index last; the
        arguments are the :data:`PARAMETERS` as arrays (one entry per link).
    """

    def build():
        from . import links
        s = links.derive(bc)
        params = [getattr(s.symbols, name) for name in links.PARAMETERS]
        return _vectorised_spec(params, [s.mass, s.damping, s.stiffness, s.wrench_q,
                                         s.wrench_v, s.wrench_a])
    return SimpleNamespace(linear=cache.cached_json(f"linear_{_tag(bc)}", build,
                                                    _vectorised_from))


@functools.cache
def numeric_plant(bc: str):
    """The rest Jacobians of :func:`hexlin.symbolic.links.derive_plant`, vectorised.

    Returns
    -------
    callable
        ``plant(*params)`` -> ``[J_top, J_bottom, J_omega, grad]``, shapes (3, 9, n_links)
        and (9, 1, n_links), over ``xi = [u, ub, th]``.
    """

    def build():
        from . import links
        s = links.derive_plant(bc)
        params = [getattr(s.symbols, name) for name in links.PARAMETERS]
        return _vectorised_spec(params, [s.J_top, s.J_bottom, s.J_omega, s.grad])
    return cache.cached_json(f"plant_{_tag(bc)}", build, _vectorised_from)


@functools.cache
def numeric_nonlinear(bc: str) -> SimpleNamespace:
    """Fast numeric functions of the nonlinear generic link ``bc`` (built once).

    Every function takes the :data:`PARAMETERS` as arrays (one entry per link, or
    broadcastable) followed by the pin motion, and returns arrays with the matrix
    indices first.

    Returns
    -------
    types.SimpleNamespace
        ``pin_dynamics(*params, u, v)`` -> ``[M_s, h]``; ``base_wrench(*params, u, v,
        a)`` -> ``[force, couple]``; ``energy(*params, u, v)`` -> ``[T, V]`` (1x1).
    """

    def build():
        from . import links
        import sympy as sp
        nl = links.derive_nonlinear(bc)
        p = links.derive(bc).symbols
        params = [getattr(p, name) for name in links.PARAMETERS]
        return {
            "pin_dynamics": _vectorised_spec([*params, *p.u, *p.v], [nl.M_s, nl.h]),
            "base_wrench": _vectorised_spec([*params, *p.u, *p.v, *p.a],
                                            [nl.base_force, nl.base_couple]),
            "energy": _vectorised_spec([*params, *p.u, *p.v],
                                       [sp.Matrix([nl.T]), sp.Matrix([nl.V])]),
        }
    def use(spec):
        functions = {name: _vectorised_from(spec[name])
                     for name in ("pin_dynamics", "base_wrench", "energy")}
        return SimpleNamespace(**functions)
    return cache.cached_json(f"nonlinear_{_tag(bc)}", build, use)


def _split_pin_dynamics(bc: str):
    """cse of ``[M_s (9), h (3)]`` split into parameter-only and motion-dependent parts."""
    import sympy as sp

    from . import links
    nl = links.derive_nonlinear(bc)
    p = links.derive(bc).symbols
    params = [getattr(p, name) for name in links.PARAMETERS]
    motion = set(p.u) | set(p.v)
    exprs = list(nl.M_s) + list(nl.h)
    replacements, reduced = sp.cse(exprs, optimizations="basic")
    pre_rep, main_rep, moving = [], [], set(motion)
    for symbol, expr in replacements:
        if expr.free_symbols & moving:
            main_rep.append((symbol, expr))
            moving.add(symbol)
        else:
            pre_rep.append((symbol, expr))
    return p, params, pre_rep, main_rep, reduced


@functools.cache
def pin_dynamics_code(bc: str):
    """``M_s`` and ``h`` of :func:`hexlin.symbolic.links.derive_nonlinear`, lambdified.

    The same symbolic expressions as ``numeric_nonlinear(bc).pin_dynamics`` (one source of the
    strut physics), split after common-subexpression elimination into the part that
    depends on the link parameters only (evaluated once per model) and the part that
    depends on the pin motion (evaluated at every right-hand-side call), without the
    generic broadcasting wrapper: the right-hand side is called ~10^4-10^5 times per run.

    Returns
    -------
    tuple
        ``(pre, main, constant_entries, varying_index)``: ``pre(*params)`` -> list of
        parameter-only subexpressions; ``main(*params, *pre_values, u1, u2, u3, v1, v2,
        v3)`` -> the varying entries of the flattened ``[M_s (9), h (3)]``;
        ``constant_entries`` (12,) holds the entries that never vary.
    """
    def build():
        p, params, pre_rep, main_rep, reduced = _split_pin_dynamics(bc)
        pre_symbols = [symbol for symbol, _ in pre_rep]
        constant = [0.0] * len(reduced)
        varying, varying_exprs = [], []
        for k, expr in enumerate(reduced):
            if expr.free_symbols:
                varying.append(k)
                varying_exprs.append(expr)
            else:
                constant[k] = float(expr)
        return {
            "pre": _lambdify_source(params, pre_symbols, lambda e: (pre_rep, e)),
            "main": _lambdify_source([*params, *pre_symbols, *p.u, *p.v], varying_exprs,
                                     lambda e: (main_rep, e)),
            "constant": constant, "varying": varying}
    def use(spec):
        return (_from_source(spec["pre"]), _from_source(spec["main"]),
                np.array(spec["constant"], dtype=float), np.array(spec["varying"], dtype=int))
    return cache.cached_json(f"pin_dynamics_{_tag(bc)}", build, use)


# -- the compiled back end ----------------------------------------------------------

def _scalar_source(bc: str) -> str:
    """Scalar Python of the pin dynamics of ``bc``: ``strut_pre_<bc>`` and ``strut_<bc>``.

    ``strut_pre_<bc>(p, pre)`` fills the parameter-only subexpressions (once per model);
    ``strut_<bc>(p, pre, u, v, out)`` the flattened ``[M_s (9), h (3)]`` of one link.
    """
    from sympy.printing.pycode import PythonCodePrinter

    from . import links
    p, params, pre_rep, main_rep, reduced = _split_pin_dynamics(bc)
    printer = PythonCodePrinter({"fully_qualified_modules": True})
    tag = _tag(bc)
    unpack = [f"    {sym.name} = p[{i}]" for i, sym in enumerate(params)]
    lines = [f"def strut_pre_{tag}(p, pre):", *unpack]
    for k, (symbol, expr) in enumerate(pre_rep):
        lines.append(f"    {symbol.name} = {printer.doprint(expr)}")
        lines.append(f"    pre[{k}] = {symbol.name}")
    lines.append("")
    lines.append("")
    lines.append(f"def strut_{tag}(p, pre, u, v, out):")
    lines += unpack
    lines += [f"    {symbol.name} = pre[{k}]" for k, (symbol, _) in enumerate(pre_rep)]
    lines += [f"    {s.name} = u[{i}]" for i, s in enumerate(p.u)]
    lines += [f"    {s.name} = v[{i}]" for i, s in enumerate(p.v)]
    for symbol, expr in main_rep:
        lines.append(f"    {symbol.name} = {printer.doprint(expr)}")
    for k, expr in enumerate(reduced):
        lines.append(f"    out[{k}] = {printer.doprint(_sp_float(expr))}")
    lines.append("")
    lines.append("")
    lines.append(f"N_PRE_{tag.upper()} = {len(pre_rep)}")
    lines.append(f"N_PARAMETERS = {len(links.PARAMETERS)}")
    return "\n".join(lines) + "\n"


def _sp_float(expr):
    """Constants as floats (so numba types every output as float64)."""
    import sympy as sp
    return sp.Float(float(expr)) if not expr.free_symbols else expr


#: A kernel file's import of another kernel file's functions (left out of the generated module).
_SIBLING_IMPORT = re.compile(r"^from \._kernels\w* import (\([^)]*\)|[^\n]*)\n", re.MULTILINE)


def _kernel_text() -> str:
    """The kernel files' text, one after the other, as one namespace.

    A kernel file that uses another's functions imports them (``from ._kernels import
    ...``, so that it reads and lints as a module); in the generated module they are
    defined above it, and that import statement is left out.
    """
    return "\n\n".join(_SIBLING_IMPORT.sub("", path.read_text(encoding="utf-8"))
                        for path in _KERNELS)


def _module_source() -> str:
    """The whole compiled module: generated strut functions plus the loop kernels."""
    def build():
        parts = ["# Generated by hexlin.symbolic.codegen from the SymPy link equations",
                 "# and hexlin/symbolic/_kernels*.py; do not edit (cache key "
                 f"{cache.source_key()}).", "import math", "", ""]
        parts += [_scalar_source(bc) for bc in ("pin-slider", "pin-pin")]
        return {"source": "\n".join(parts) + "\n\n" + _kernel_text()}
    def use(spec):
        compile(spec["source"], "<hexlin-generated>", "exec")  # whole and valid Python
        return spec["source"]
    return cache.cached_json("compiled_source", build, use)


def numba_available() -> bool:
    """True if the compiled back end is usable (numba importable, ``HEXLIN_NUMBA`` not 0).

    Returns
    -------
    bool
    """
    if os.environ.get("HEXLIN_NUMBA", "1").strip().lower() in ("0", "off", "false", "no"):
        return False
    return importlib.util.find_spec("numba") is not None


def _load_module(source: str, jit: bool, name: str | None = None):
    """Import the generated module from a file in the cache (numba caches beside it).

    Without a usable cache the module is built in memory (nothing is written, no
    machine code is cached). A damaged numba cache file is a miss (:class:`_MissOnFailure`).
    """
    d = cache.entry_dir()
    name = name or f"hexlin_generated_{cache.source_key()}"
    path = None
    if d is not None:
        path = d / "hexlin_rhs.py"
        try:
            if not path.is_file() or path.read_bytes() != source.encode("utf-8"):
                cache.write_text(path, source)
        except OSError:
            path = None
    # numba keeps its machine code in __pycache__ beside the file: it must be private too
    cached = jit and path is not None and cache.private_dir(d / "__pycache__")
    if path is not None:
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    else:
        module = types.ModuleType(name)
        exec(compile(source, f"<{name}>", "exec"), vars(module))  # noqa: S102 (our own code)
    if jit:
        import numba
        inline = set(getattr(module, "INLINE", ()))
        for key, value in list(vars(module).items()):
            if inspect.isfunction(value) and value.__module__ == name:
                # a kernel's stages are inlined into it (numba IR: the same operations)
                options = {"inline": "always"} if key in inline else {}
                dispatcher = numba.njit(cache=cached, fastmath=False, **options)(value)
                if cached:
                    _MissOnFailure.install(dispatcher)
                setattr(module, key, dispatcher)
    sys.modules.setdefault(name, module)
    return module


class _MissOnFailure:
    """A numba dispatcher's disk cache for which any failure to load is a miss.

    numba raises on an empty or garbage ``.nbi``/``.nbc`` file at the first call (an
    ``EOFError`` from pickle deep in the integrator); here the index is flushed, the
    function compiled and the cache written again (one warning). A failure to save
    leaves the function compiled in memory.
    """

    def __init__(self, inner):
        self._inner = inner

    @classmethod
    def install(cls, dispatcher) -> None:
        inner = getattr(dispatcher, "_cache", None)
        if inner is not None and hasattr(inner, "load_overload"):
            dispatcher._cache = cls(inner)

    def __getattr__(self, attribute):
        return getattr(self._inner, attribute)

    def load_overload(self, sig, target_context):
        try:
            return self._inner.load_overload(sig, target_context)
        except Exception as error:
            try:
                self._inner.flush()
            except Exception:
                pass
            reason = " ".join(f"{type(error).__name__}: {error}".split())[:100]
            cache.warn_once(f"numba's machine-code cache in {self._inner.cache_path} "
                            f"was unusable ({reason}); it is rebuilt")
            return None

    def save_overload(self, sig, data):
        try:
            self._inner.save_overload(sig, data)
        except Exception:
            pass


@functools.cache
def compiled(jit: bool | None = None) -> SimpleNamespace:
    """The compiled right-hand-side kernels (see the module docstring).

    Parameters
    ----------
    jit : bool, optional
        Compile with numba (default: :func:`numba_available`). ``False`` gives the same
        functions as plain Python (slow; for tests of the generated code).

    Returns
    -------
    types.SimpleNamespace
        ``module``: the generated module (``strut_pre_pin_slider``, ``strut_pin_slider``,
        ..., and the kernels of :mod:`hexlin.symbolic._kernels` and
        :mod:`~hexlin.symbolic._kernels_compliant`); ``jit``: whether it is
        compiled.
    """
    if jit is None:
        jit = numba_available()
    return SimpleNamespace(module=_load_module(_module_source(), bool(jit)), jit=bool(jit))


#: The arguments of :func:`numeric_pin`, in order.
PIN_PARAMETERS = ("n1", "n2", "n3", "L", "k", "c", "eta_t", "m_t", "I_t", "eta_b", "m_b",
                   "I_b")


@functools.cache
def numeric_pin(bc: str):
    """Pin-level link matrices as one numpy function (built once per process).

    The linearised link in its own pin displacement ``u`` (before the map to payload
    coordinates that :func:`numeric` includes), for batched design studies.

    Parameters
    ----------
    bc : str
        Boundary condition.

    Returns
    -------
    callable
        ``f(*values)`` of the 12 :data:`PIN_PARAMETERS` arrays (one entry per link),
        giving an array of shape ``(81, R)``: the 9 flattened 3x3 matrices ``M0, C0, K0``,
        the base force maps for ``u, v, a`` and the base couple maps for ``u, v, a``.
    """

    def build():
        from . import links
        s = links.derive(bc)
        matrices = [s.M0, s.C0, s.K0, *s.force_uva, *s.couple_uva]
        args = [getattr(s.symbols, name) for name in PIN_PARAMETERS]
        return {"source": _lambdify_source(args, [e for mat in matrices for e in mat], True)}
    raw = cache.cached_json(f"pin_{_tag(bc)}", build, lambda spec: _from_source(spec["source"]))

    def evaluate(*values):
        entries = raw(*values)
        out = np.empty((81, len(values[0])))
        for i, e in enumerate(entries):
            out[i] = e
        return out

    return evaluate
