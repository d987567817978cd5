"""Results: what every analysis hands back (frequency responses, modes)."""

from .modes import Modes, is_rotation
from .response import FrequencyResponse

__all__ = ["FrequencyResponse", "Modes", "is_rotation"]
