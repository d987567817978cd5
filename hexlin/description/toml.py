"""Model files in TOML: the description a user writes, turned into a Manipulator.

The TOML format (SI units, angles in radians) is documented in the guide page
``docs/guide/models.md`` ("Model files") and ``docs/file_formats.rst``. The file is
read and parsed by :mod:`hexlin.io.toml` (values as data only: nothing from a file is
ever evaluated); this module builds the :class:`~hexlin.description.model.Manipulator`
from those plain data (:func:`model_from_dict`) and writes one back (:func:`model_toml`).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..errors import ModelError, shown
# read_text and parse_toml stay importable from here (design's study reader uses them)
from ..io.files import read_text  # noqa: F401
from ..io.toml import parse_toml, read_toml, toml_value  # noqa: F401
from .validate import known_keys
from .geometry import PRESETS, hexapod_links, hexapod_parameters, preset
from .joints import joint_from_dict
from .model import BOUNDARY_CONDITIONS, Manipulator, Payload, Strut, links_from_dicts
from .rotors import rotors_from_dicts

TOP_LEVEL_KEYS = ("name", "bc", "reference_point", "locked", "payload", "strut", "joint",
                  "top_joint", "hexapod", "links", "rotors")
PAYLOAD_KEYS = ("mass", "inertia", "orientation")
HEXAPOD_KEYS = ("L", "r_t", "r_b", "beta", "gamma", "phi_t", "cm_below")


def _table(data: Mapping, key: str, required: bool = True):
    if key not in data:
        if required:
            raise ModelError(f"{key}: missing (required table [{key}])")
        return None
    value = data[key]
    if not isinstance(value, Mapping):
        raise ModelError(f"{key}: must be a table, got {shown(value)}")
    return value


def model_from_dict(data: Mapping, name: str = "model") -> Manipulator:
    """Build a Manipulator from the parsed TOML structure (``docs/guide/models.md``).

    Parameters
    ----------
    data : mapping
        Top-level keys ``bc``, ``reference_point``, ``locked``, ``name`` and tables
        ``payload``, ``strut`` and either ``hexapod`` or ``links``.
    name : str
        Label used when ``data`` has no ``name``.

    Returns
    -------
    Manipulator
    """
    if not isinstance(data, Mapping):
        raise ModelError(f"model: must be a table, got {shown(data)}")
    known_keys(data, TOP_LEVEL_KEYS, "")
    bc = data.get("bc", "pin-slider")
    if bc not in BOUNDARY_CONDITIONS:
        raise ModelError(f"bc: must be one of {', '.join(BOUNDARY_CONDITIONS)}, got {shown(bc)}")
    payload_data = _table(data, "payload")
    known_keys(payload_data, PAYLOAD_KEYS, "payload")
    for key in ("mass", "inertia"):
        if key not in payload_data:
            raise ModelError(f"payload.{key}: missing (required payload field)")
    payload = Payload(**payload_data)
    strut_data = _table(data, "strut", required=False)
    strut = Strut.from_dict(strut_data) if strut_data is not None else None
    joints = {name: joint_from_dict(data[name], where=name) if name in data else None
              for name in ("joint", "top_joint")}
    has_hexapod, has_links = "hexapod" in data, "links" in data
    if has_hexapod == has_links:
        raise ModelError("hexapod/links: give exactly one of a [hexapod] table or [[links]] "
                         f"tables, got {'both' if has_hexapod else 'neither'}")
    if has_hexapod:
        geometry = _table(data, "hexapod")
        known_keys(geometry, HEXAPOD_KEYS, "hexapod")
        for key in ("beta", "gamma"):
            if key not in geometry:
                raise ModelError(f"hexapod.{key}: missing (required hexapod angle, rad)")
        if strut is None:
            raise ModelError("strut: missing (a [hexapod] needs a [strut] table)")
        links = tuple(dataclasses.replace(link, **joints)
                      for link in hexapod_links(strut, bc=bc, **geometry))
    else:
        entries = data["links"]
        if not isinstance(entries, list) or not entries:
            raise ModelError(f"links: must be a non-empty array of tables, got {shown(entries)}")
        links = links_from_dicts(entries, strut, bc, **joints)
    rotors = rotors_from_dicts(data["rotors"]) if "rotors" in data else ()
    return Manipulator(payload=payload, links=links,
                       reference_point=data.get("reference_point"),
                       locked=_locked(data.get("locked", [])),
                       name=data.get("name", name), rotors=rotors)


def _locked(value):
    if not isinstance(value, list):
        raise ModelError(f"locked: must be a list of motion names, got {shown(value)}")
    return tuple(value)


def load_model(source: str | os.PathLike) -> Manipulator:
    """A preset name (``hexapod1``, ``hexapod2``, ``hexapod3``, ``bipod``) or a TOML file.

    Parameters
    ----------
    source : str or path-like
        A preset name, or the path of a model file ending in ``.toml`` (the format is
        described in ``docs/guide/models.md`` and ``docs/file_formats.rst``).

    Returns
    -------
    Manipulator
    """
    text = os.fspath(source)
    if text in PRESETS:
        return preset(text)
    path = Path(text)
    if path.suffix.lower() != ".toml" and not path.exists():
        raise ModelError(f"model: {shown(text)} is neither a preset ({', '.join(PRESETS)}) "
                         "nor a .toml file")
    return model_from_dict(read_toml(path, "model"), name=path.stem)


def _rotor_lines(data: dict) -> list:
    """``[[rotors]]`` tables of a model's plain data (none without rotors)."""
    lines = []
    for rotor in data.get("rotors", []):
        lines += ["", "[[rotors]]"] + [f"{key} = {toml_value(value)}"
                                       for key, value in rotor.items()]
    return lines


def model_toml(manipulator, comment: str = "") -> str:
    """A model file (the TOML format of ``docs/guide/models.md``) of any Manipulator.

    A radially symmetric hexapod of Sec. 4.4 (six links of one strut, one BC and one joint
    each, which :func:`~hexlin.description.geometry.hexapod_parameters` recognises, the
    presets among them) is written as ``[strut]``, ``[joint]`` and ``[hexapod]`` tables, so
    that editing ``L`` or an angle in the file changes the geometry; any other model as
    explicit ``[[links]]``. ``reference_point`` is written only where it is not the
    default (the base joints' centroid), so that G follows an edited geometry.

    Parameters
    ----------
    manipulator : Manipulator
    comment : str, optional
        A comment line at the top (e.g. the design's metrics).

    Returns
    -------
    str
        TOML that :func:`load_model` and ``python -m hexlin.bode`` read; it loads back as
        the same model (the same links to 1e-12 m).
    """
    data = manipulator.to_dict()
    links = manipulator.links
    lines = [f"# {line}" for line in comment.splitlines()] if comment else []
    lines.append(f"name = {toml_value(data['name'])}")
    centroid = np.mean([link.base_joint for link in links], axis=0)
    scale = max(float(np.abs(centroid).max()), manipulator.length_scale)
    if np.abs(manipulator.reference_point - centroid).max() > 1e-12 * scale:
        lines.append(f"reference_point = {toml_value(data['reference_point'])}")
    lines.append(f"locked = {toml_value(data['locked'])}")
    geometry = hexapod_parameters(links)
    uniform = all((link.bc, link.joint, link.top_joint)
                  == (links[0].bc, links[0].joint, links[0].top_joint) for link in links)
    def table(header, values):
        return ["", header] + [f"{key} = {toml_value(value)}" for key, value in values.items()]

    if geometry is not None and uniform:
        first = data["links"][0]
        lines.append(f"bc = {toml_value(links[0].bc)}")
        lines += table("[payload]", data["payload"]) + table("[strut]", first["strut"])
        for name in ("joint", "top_joint"):
            if name in first:
                lines += table(f"[{name}]", first[name])
        lines += table("[hexapod]  # Sec. 4.4; the strut length is strut.L", geometry)
        return "\n".join(lines + _rotor_lines(data)) + "\n"
    lines += ["", "[payload]"]
    for key, value in data["payload"].items():
        lines.append(f"{key} = {toml_value(value)}")
    for link in data["links"]:
        lines += ["", "[[links]]"]
        for key, value in link.items():
            lines.append(f"{key} = {toml_value(value)}")
    return "\n".join(lines + _rotor_lines(data)) + "\n"

