"""What the user describes: payload, struts, links, joints, hexapod geometry, TOML files.

Plain validated data in SI units; nothing here knows about equations of motion.
"""

from .geometry import PRESETS, TABLE2_STRUT, preset
from .joints import JointStiffness
from .model import Link, Manipulator, Payload, Strut
from .rotors import Rotor
from .toml import load_model, model_from_dict

__all__ = ["JointStiffness", "Link", "Manipulator", "PRESETS", "Payload", "Rotor", "Strut",
           "TABLE2_STRUT", "load_model", "model_from_dict", "preset"]
