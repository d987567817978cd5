"""TOML files read as data (nothing in a file is evaluated) and TOML values written.

The readers of model, structure, sources, requirement and study files go through
:func:`read_toml` (a regular file of bounded size, :func:`hexlin.io.files.read_text`,
then :func:`parse_toml`); :func:`toml_value` writes one value back in full precision
(:func:`hexlin.description.toml.model_toml` builds a model file from them).
"""

from __future__ import annotations

import json
import math
import sys

import numpy as np

from ..errors import ModelError, shown_path
from .files import read_text

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def parse_toml(text: str, path, field: str) -> dict:
    """Parse TOML text read from ``path`` (values as data: nothing is evaluated).

    Parameters
    ----------
    text : str
        The file's content.
    path : path-like
        Where it came from, for the message.
    field : str
        What the file is, for the message.

    Returns
    -------
    dict
    """
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ModelError(f"{field}: {shown_path(path)} is not valid TOML: "
                         f"{str(error)[:200]}") from None
    except RecursionError:
        raise ModelError(f"{field}: {shown_path(path)} is not valid TOML: nested too "
                         "deeply") from None


def read_toml(path, field: str) -> dict:
    """Read (:func:`~hexlin.io.files.read_text`) and parse (:func:`parse_toml`) a TOML file.

    Parameters
    ----------
    path : path-like
        The file.
    field : str
        What the file is, for the message.

    Returns
    -------
    dict
    """
    return parse_toml(read_text(path, field), path, field)


def toml_value(v) -> str:
    """One TOML value (numbers in full precision, strings JSON-quoted).

    Parameters
    ----------
    v : bool, int, float, str, list, tuple or dict
        The value (lists and tables nested as deep as needed).

    Returns
    -------
    str
        Its TOML text (``1.5``, ``"name"``, ``[1, 2]``, ``{ a = 1 }``).
    """
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + " }"
    raise ModelError(f"model: cannot write {v!r} as TOML")



__all__ = ["parse_toml", "read_toml", "toml_value"]
