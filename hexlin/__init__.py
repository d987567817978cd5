"""hexlin: vibration transmission of hexapod isolation platforms and parallel manipulators."""
from .errors import ModelError
from .model import Link, Manipulator, Payload, Strut

__all__ = ["Link", "Manipulator", "ModelError", "Payload", "Strut"]
__version__ = "0.1.0"
