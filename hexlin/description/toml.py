"""Model files in TOML: the description a user writes, read as data.

The TOML format (SI units, angles in radians) is documented in the README. Values are
read as data only: nothing from a file is ever evaluated.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import stat
import sys
from collections.abc import Mapping
from pathlib import Path

from ..errors import SHOWN_PATH_LIMIT, ModelError, shown
from .validate import known_keys
import numpy as np

from .geometry import PRESETS, hexapod_links, hexapod_parameters, preset
from .joints import joint_from_dict
from .model import BOUNDARY_CONDITIONS, Manipulator, Payload, Strut, links_from_dicts
from .rotors import rotors_from_dicts

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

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
    """Build a Manipulator from the parsed TOML structure (see README).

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


#: Largest model, sources or study file read (bytes): a description is a few kB.
MAX_FILE_BYTES = 16 * 2 ** 20


def read_bytes(path, field: str, limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of a regular file, at most ``limit`` of them, or a ModelError.

    A FIFO, a device (``/dev/zero``) or a folder is refused before anything is read.

    Parameters
    ----------
    path : path-like
        The file.
    field : str
        What the file is, for the message (``model``, ``sources``, ...).
    limit : int
        Largest size accepted (bytes).

    Returns
    -------
    bytes
    """
    text = os.fspath(path)
    where = shown(text, SHOWN_PATH_LIMIT)
    try:
        info = os.stat(text)
    except FileNotFoundError:
        raise ModelError(f"{field}: file {where} does not exist") from None
    except OSError as error:
        raise ModelError(f"{field}: cannot read {where}: {error.strerror}") from None
    if not stat.S_ISREG(info.st_mode):
        raise ModelError(f"{field}: {where} is not a regular file")
    if info.st_size > limit:
        raise ModelError(f"{field}: {where} has {info.st_size} bytes, more than the "
                         f"{limit} accepted")
    try:
        with open(text, "rb") as stream:
            data = stream.read(limit + 1)
    except OSError as error:
        raise ModelError(f"{field}: cannot read {where}: {error.strerror}") from None
    if len(data) > limit:
        raise ModelError(f"{field}: {where} is larger than {limit} bytes")
    return data


def read_text(path, field: str, limit: int = MAX_FILE_BYTES) -> str:
    """The UTF-8 text of a regular file, at most ``limit`` bytes (:func:`read_bytes`).

    Parameters
    ----------
    path : path-like
        The file.
    field : str
        What the file is, for the message (``model``, ``sources``, ...).
    limit : int
        Largest size accepted (bytes).

    Returns
    -------
    str
    """
    try:
        return read_bytes(path, field, limit).decode("utf-8")
    except UnicodeDecodeError:
        raise ModelError(f"{field}: {shown(os.fspath(path), SHOWN_PATH_LIMIT)} is not UTF-8 "
                         "text") from None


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
        raise ModelError(f"{field}: {shown(os.fspath(path))} is not valid TOML: "
                         f"{str(error)[:200]}") from None
    except RecursionError:
        raise ModelError(f"{field}: {shown(os.fspath(path))} is not valid TOML: nested too "
                         "deeply") from None


def read_toml(path, field: str) -> dict:
    """Read (:func:`read_text`) and parse (:func:`parse_toml`) a TOML file.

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


#: Largest UFF file read (bytes): pyuff reads a file whole, in memory, several times its
#: size; a measured PSD or FRF set is a few MB.
MAX_UFF_BYTES = 256 * 2 ** 20


def check_npz_sizes(path, field: str, limit: int) -> None:
    """Refuse an ``.npz`` whose array headers declare more than ``limit`` entries.

    Only the ``.npy`` headers are read (the shape is declared there), so a small
    compressed member that would inflate to gigabytes is refused before that.

    Parameters
    ----------
    path : path-like
        The ``.npz`` file.
    field : str
        What the file is, for the message (``structure.file``).
    limit : int
        Largest number of entries of one array.

    Raises
    ------
    ModelError
        Naming the file, the array, its shape and the limit (or saying that the file is
        not an ``.npz``).
    """
    import zipfile

    text = shown(os.fspath(path))
    try:
        with zipfile.ZipFile(path) as archive:
            for info in archive.infolist():
                if not info.filename.endswith(".npy"):
                    continue
                with archive.open(info) as stream:
                    version = np.lib.format.read_magic(stream)
                    read = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                            else np.lib.format.read_array_header_2_0)
                    shape = read(stream, max_header_size=10_000)[0]
                entries = math.prod(shape)
                if entries > limit:
                    raise ModelError(f"{field}: {text}: array {shown(info.filename[:-4])} "
                                     f"is {' x '.join(map(str, shape))}, {entries} entries, "
                                     f"more than the {limit} accepted")
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as error:
        if isinstance(error, ModelError):
            raise
        raise ModelError(f"{field}: cannot read {text} as .npz ({str(error)[:100]})") from None


def read_uff(path, field: str) -> list:
    """The records of a Universal File Format file (the test labs' exchange format).

    Read through pyuff (the ``budget`` extra), imported only here.

    Parameters
    ----------
    path : path-like
        The ``.uff``/``.unv`` file.
    field : str
        What the file is, for the message (``sources[0].file``, ``structure.file``).

    Returns
    -------
    list of dict
        pyuff's records (``type``, ``func_type``, ``x``, ``data``, ...).
    """
    try:
        import pyuff
    except ImportError:
        raise ModelError(f"{field}: reading UFF needs pyuff; install it with "
                         "pip install \"hexlin[budget]\"") from None
    path = Path(os.fspath(path))
    if not path.is_file():
        raise ModelError(f"{field}: {shown(os.fspath(path))} does not exist")
    size = path.stat().st_size
    if size > MAX_UFF_BYTES:
        raise ModelError(f"{field}: {shown(os.fspath(path))} has {size} bytes, more than the "
                         f"{MAX_UFF_BYTES} accepted")
    try:
        records = pyuff.UFF(os.fspath(path)).read_sets()
    except Exception as error:  # pyuff raises bare Exceptions on malformed files
        # pyuff's message may quote the file: name the error's type only
        raise ModelError(f"{field}: {path.name} is not a readable UFF file (UFF 58 records "
                         f"expected; pyuff raised {type(error).__name__})") from None
    records = [records] if isinstance(records, dict) else list(records)
    if not records and size:  # pyuff skips a set it cannot finish: a cut file reads empty
        raise ModelError(f"{field}: {path.name} is truncated or unreadable: {size} bytes "
                         "but no complete UFF record")
    return records


def load_model(source: str | os.PathLike) -> Manipulator:
    """A preset name (``hexapod1``, ``hexapod2``, ``hexapod3``, ``bipod``) or a TOML file.

    Parameters
    ----------
    source : str or path-like
        A preset name, or the path of a model file ending in ``.toml`` (the format is
        described in the README and in ``docs/file_formats.rst``).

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


def _toml_value(v) -> str:
    """One TOML value (numbers in full precision, strings JSON-quoted)."""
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
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise ModelError(f"model: cannot write {v!r} as TOML")


def _rotor_lines(data: dict) -> list:
    """``[[rotors]]`` tables of a model's plain data (none without rotors)."""
    lines = []
    for rotor in data.get("rotors", []):
        lines += ["", "[[rotors]]"] + [f"{key} = {_toml_value(value)}"
                                       for key, value in rotor.items()]
    return lines


def model_toml(manipulator, comment: str = "") -> str:
    """A model file (the README's TOML format) of any Manipulator.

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
    lines.append(f"name = {_toml_value(data['name'])}")
    centroid = np.mean([link.base_joint for link in links], axis=0)
    scale = max(float(np.abs(centroid).max()), manipulator.length_scale)
    if np.abs(manipulator.reference_point - centroid).max() > 1e-12 * scale:
        lines.append(f"reference_point = {_toml_value(data['reference_point'])}")
    lines.append(f"locked = {_toml_value(data['locked'])}")
    geometry = hexapod_parameters(links)
    uniform = all((link.bc, link.joint, link.top_joint)
                  == (links[0].bc, links[0].joint, links[0].top_joint) for link in links)
    def table(header, values):
        return ["", header] + [f"{key} = {_toml_value(value)}" for key, value in values.items()]

    if geometry is not None and uniform:
        first = data["links"][0]
        lines.append(f"bc = {_toml_value(links[0].bc)}")
        lines += table("[payload]", data["payload"]) + table("[strut]", first["strut"])
        for name in ("joint", "top_joint"):
            if name in first:
                lines += table(f"[{name}]", first[name])
        lines += table("[hexapod]  # Sec. 4.4; the strut length is strut.L", geometry)
        return "\n".join(lines + _rotor_lines(data)) + "\n"
    lines += ["", "[payload]"]
    for key, value in data["payload"].items():
        lines.append(f"{key} = {_toml_value(value)}")
    for link in data["links"]:
        lines += ["", "[[links]]"]
        for key, value in link.items():
            lines.append(f"{key} = {_toml_value(value)}")
    return "\n".join(lines + _rotor_lines(data)) + "\n"
