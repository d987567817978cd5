"""Sphinx configuration of the hexlin documentation.

Build with ``python -m sphinx -W -b html docs docs/_build/html`` from the repository
root. Nothing is fetched from the network (no intersphinx). The notebooks are executed
during the build (``HEXLIN_NOTEBOOK_FAST=1`` unless set otherwise, their coarse grids),
their outputs cached beside the output folder (``docs/_build/.jupyter_cache``) keyed by
their code cells, so a rebuild executes only the notebooks that changed; a notebook that
fails fails the build. ``HEXLIN_DOCS_EXECUTE=0`` renders them as stored, without
outputs; ``HEXLIN_DOCS_EXECUTE=01_bipod_plateau,05_*`` executes only the notebooks whose
names match (``tests/test_docs.py`` executes one, to keep the suite's time down).
"""

import fnmatch
import importlib
import inspect
import os
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
# The notebook kernels are subprocesses: they import this checkout's hexlin and use the
# notebooks' fast grids, as tests/test_notebooks.py runs them. Their figures must go to the
# inline backend (MPLBACKEND=Agg, which the tests set, would draw them nowhere: no image).
os.environ["PYTHONPATH"] = os.pathsep.join(
    [str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])
os.environ["MPLBACKEND"] = "module://matplotlib_inline.backend_inline"
os.environ.setdefault("HEXLIN_NOTEBOOK_FAST", "1")

import hexlin  # noqa: E402

project = "hexlin"
author = "the hexlin authors"
copyright = "the hexlin authors, MIT licence"
version = release = hexlin.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_nb",
]

# The notebooks (docs/examples -> ../notebooks) are executed, with a cache beside the
# output folder (myst-nb's default: <outdir>/../.jupyter_cache; jupyter-cache keys it by
# the code cells, so an unchanged notebook is not run again). An exception in a cell fails the
# build; the notebooks' last cells assert their numbers, so a wrong number fails it too.
# The cache key is the code, not the environment: after changing HEXLIN_NOTEBOOK_FAST,
# delete the cache folder (or build into another folder).
_EXECUTE = os.environ.get("HEXLIN_DOCS_EXECUTE", "1").strip()
nb_execution_mode = "off" if _EXECUTE == "0" else "cache"
if _EXECUTE not in ("0", "1"):
    _wanted = [w.strip().removesuffix(".ipynb") for w in _EXECUTE.split(",") if w.strip()]
    nb_execution_excludepatterns = [
        f"examples/{path.name}" for path in sorted((ROOT / "notebooks").glob("*.ipynb"))
        if not any(fnmatch.fnmatch(path.stem, w) for w in _wanted)]
nb_execution_raise_on_error = True
nb_execution_timeout = 300           # per cell, s (tests/test_notebooks.py's CELL_TIMEOUT_S)
nb_execution_show_tb = True          # the failing cell's traceback in the build log
myst_enable_extensions = ["dollarmath"]
myst_heading_anchors = 3

# Every cross-reference must resolve (a broken :func: or :class: fails the -W build),
# except these, which are not documented objects of this site:
nitpicky = True
nitpick_ignore_regex = [
    # Other projects' objects: the build fetches nothing, so there is no intersphinx
    # inventory of the standard library, SciPy or NumPy to link them to.
    (r"py:.*", r"(argparse|abc|os|typing|collections|concurrent|pathlib|scipy|numpy|"
               r"control|matplotlib|pandas|pyarrow|dask|pymoo|sympy)\..*"),
    # Private names (a leading underscore): a private base class that show-inheritance
    # names (``_ValueEquality``), a private module or helper a docstring mentions.
    (r"py:.*", r"(.*\.)?_[A-Za-z]\w*(\..*)?"),
    # Module constants named in docstrings (``BAND_SLAB``, ``MODAL_PROBES``,
    # ``PLANAR``): plain module data without a ``#:`` comment is not an autodoc object;
    # the docstring that names one states what it is.
    (r"py:data", r"(.*\.)?[A-Z][A-Z0-9_]*"),
    # Dataclass fields and attributes listed in a numpydoc Attributes section
    # (``vectors``, ``shapes``, ``coordinates``): numpydoc renders them as a table, not as
    # objects a reference can point at.
    (r"py:attr", r".*"),
]
nitpick_ignore = [
    # The compiled right-hand side NonlinearModel.rhs returns: a closure, not an attribute.
    ("py:meth", "rhs_compiled"),
]

# The guide pages (docs/guide/*.md) are MyST Markdown, so the text moved from the README
# keeps its form; their code blocks are run by tests/test_examples.py.
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
root_doc = "index"
exclude_patterns = ["_build", "**.ipynb_checkpoints"]

autodoc_member_order = "bysource"
autodoc_typehints = "none"          # the numpydoc sections carry the types
autodoc_default_options = {"show-inheritance": True}  # members: per directive
autosummary_generate = False        # tables only; no stub files written into docs/
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# MathJax is loaded by the reader's browser; the build itself fetches nothing.
html_theme = "alabaster"
html_title = f"hexlin {release}"
html_static_path = []
html_theme_options = {"description": "Vibration transmission of hexapod isolation platforms",
                      "fixed_sidebar": True}


# --------------------------------------------------------------- cross-references
# hexlin's docstrings name objects the way Python code would: by a short name visible in
# the referring module (``:func:`plan_run``` in hexlin.timedomain.run), or by the public
# re-export (``hexlin.linearize``, ``hexlin.structure.matrices``), while Sphinx knows each
# object under the module that defines it. A reference Sphinx cannot find is looked up as
# Python would (the referring class, its module, its package, then the absolute name), and
# linked to the object found there if that object is documented under its defining module's
# name. Nothing is guessed: an unknown name stays a warning (nitpicky, -W: an error).

def _lookup(path):
    """The object at a dotted path (importing its longest module prefix), or None."""
    parts = path.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        except Exception:  # noqa: BLE001 - a name that is not a module path
            return None
        for part in parts[i:]:
            obj = getattr(obj, part, _MISSING)
            if obj is _MISSING:
                return None
        return obj
    return None


_MISSING = object()


def _documented_name(obj, accessed, objects):
    """The name under which Sphinx documents ``obj`` (reached as ``accessed``), or None."""
    if accessed in objects:
        return accessed
    if inspect.ismodule(obj):
        return obj.__name__ if obj.__name__ in objects else None
    module, qualname = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
    if isinstance(module, str) and isinstance(qualname, str):
        name = f"{module}.{qualname}"
        if name in objects:
            return name
    # data (a tuple, a number): the documented entry of the same name holding this object
    leaf = accessed.rsplit(".", 1)[-1]
    same = [name for name in objects if name.rsplit(".", 1)[-1] == leaf
            and _lookup(name) is obj]
    return same[0] if len(same) == 1 else None


def _resolve_as_python(app, env, node, contnode):
    if node.get("refdomain") != "py":
        return None
    target = node["reftarget"].lstrip(".~")
    module, cls = node.get("py:module"), node.get("py:class")
    domain = env.get_domain("py")
    objects = domain.objects
    package = module.rsplit(".", 1)[0] if module and "." in module else None
    scopes = [f"{module}.{cls}" if module and cls else None, module, package, None]
    internal = False
    for scope in scopes:
        path = f"{scope}.{target}" if scope else target
        obj = _lookup(path)
        if obj is None:
            continue
        name = _documented_name(obj, path, objects)
        if name is not None:
            return domain.resolve_xref(env, node["refdoc"], app.builder, "obj", name, node,
                                       contnode)
        internal = internal or str(getattr(obj, "__module__", "")).startswith("hexlin")
    # A short name of a sibling module's object (``:func:`steady_state``` in planning.py for
    # hexlin.timedomain.run.steady_state): the documented objects of that name and the role's
    # kind, the one nearest the referring module (longest common module prefix), if unique.
    kinds = domain.objtypes_for_role(node["reftype"]) or []
    found = [name for name, entry in objects.items()
             if name.endswith("." + target) and entry.objtype in kinds]
    if module and found:
        def shared(name):
            a, b = name.split("."), module.split(".")
            return next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), min(len(a), len(b)))
        best = max(map(shared, found))
        found = [name for name in found if shared(name) == best]
    # (Without a referring module, as in an autosummary table of a page: the unique one.)
    if len(found) == 1 and (module is None or module.startswith("hexlin")):
        return domain.resolve_xref(env, node["refdoc"], app.builder, "obj", found[0], node,
                                   contnode)
    # A hexlin function that exists but is internal (not in its module's __all__, so on no
    # API page): the name is right, there is nothing to link to; shown as code.
    return contnode if internal else None


def setup(app):
    app.connect("missing-reference", _resolve_as_python)
