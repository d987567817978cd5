"""Results: what every analysis hands back (frequency responses, modes, spectra)."""

from .modes import Modes, is_rotation
from .response import FrequencyResponse
from .spectrum import Spectrum

__all__ = ["FrequencyResponse", "Modes", "Spectrum", "is_rotation"]
