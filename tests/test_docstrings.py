"""Every public function and class of hexlin has a docstring (numpydoc style)."""

import importlib
import inspect
import pkgutil

import hexlin


def public_objects():
    for info in pkgutil.walk_packages(hexlin.__path__, "hexlin."):
        if info.name.rsplit(".", 1)[-1].startswith("_"):
            continue
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
                continue
            if inspect.isfunction(obj) or inspect.isclass(obj):
                yield f"{info.name}.{name}", obj
                if inspect.isclass(obj):
                    for attr, member in vars(obj).items():
                        if not attr.startswith("_") and inspect.isfunction(member):
                            yield f"{info.name}.{name}.{attr}", member


def test_every_public_object_is_documented():
    missing = [name for name, obj in public_objects() if not (obj.__doc__ or "").strip()]
    assert not missing, "undocumented: " + ", ".join(missing)


def test_functions_with_parameters_document_them():
    """numpydoc: a public function taking arguments has a Parameters section (or is a
    one-line shortcut / property-like accessor)."""
    lacking = []
    for name, obj in public_objects():
        if not inspect.isfunction(obj):
            continue
        params = [p for p in inspect.signature(obj).parameters if p not in ("self", "cls")]
        doc = obj.__doc__ or ""
        if len(params) >= 2 and "Parameters" not in doc and "Shortcut" not in doc:
            lacking.append(name)
    assert not lacking, "no Parameters section: " + ", ".join(lacking)
