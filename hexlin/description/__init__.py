"""What the user describes: payload, struts, links, joints, hexapod geometry, TOML files.

Plain validated data in SI units; nothing here knows about equations of motion. The
public names are imported from their modules on first use (:mod:`hexlin.lazy`), so that
a command line's argument parser reads :data:`PRESETS` without loading NumPy.
"""

from ..lazy import lazy_attributes

#: The built-in models (:func:`hexlin.description.geometry.preset`).
PRESETS = ("hexapod1", "hexapod2", "hexapod3", "bipod")

_LAZY = {"TABLE2_STRUT": "geometry", "preset": "geometry", "JointStiffness": "joints",
         "Link": "model", "Manipulator": "model", "Payload": "model", "Strut": "model",
         "Rotor": "rotors", "load_model": "toml", "model_from_dict": "toml"}

__all__ = ["JointStiffness", "Link", "Manipulator", "PRESETS", "Payload", "Rotor", "Strut",
           "TABLE2_STRUT", "load_model", "model_from_dict", "preset"]

__getattr__, __dir__ = lazy_attributes(
    globals(), _LAZY, ("geometry", "joints", "model", "rotors", "toml", "validate"))
