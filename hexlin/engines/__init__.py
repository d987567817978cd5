"""Engines: a model description in, a :class:`~hexlin.engines.model.LinearModel` out.

Two formulations behind one interface, as sympy.physics.mechanics keeps Kane's and
Lagrange's methods behind one linearizer: :mod:`.ideal` sums the symbolic link
contributions of ideal joints in payload coordinates; :mod:`.constrained` builds maximal
coordinates with exact constraints for compliant joints. :func:`linearize` picks one;
both return the same kind of model (:mod:`.model`, :mod:`.linalg`, :mod:`.plants`).
"""

from __future__ import annotations

import numpy as np

from ..description.model import Manipulator
from ..errors import ModelError
from ..results import FrequencyResponse, Modes
from .model import LinearModel
from .modal import ModalForm
from .system import LinearSystem
from .constrained import linearize_compliant
from .ideal import linearize_ideal
from .rotors import add_rotors


def linearize(manipulator: Manipulator, joint_moments: bool = True) -> LinearModel:
    """The linear model of a manipulator about rest (M, C, K and output maps).

    Parameters
    ----------
    manipulator : Manipulator
        The model description.
    joint_moments : bool
        Include the base joints' reaction couples in the total base moment (default:
        the physical total). ``False`` reproduces the paper's printed mu_r,G, which
        sums only the moments of the axial forces about G.

    Returns
    -------
    LinearModel
        From the ideal engine, or the constrained one when a link has a compliant base
        or top joint (``Link.joint``, ``Link.top_joint``); its coordinates then include
        the strut pieces' joint deformations. The manipulator's rotors are added at their
        ``speed_rpm`` (:func:`hexlin.engines.rotors.add_rotors`): a rotor on bearings
        appends its five coordinates.

    Raises
    ------
    ModelError
        If a free payload motion is resisted by no strut.
    """
    if not isinstance(manipulator, Manipulator):
        raise ModelError(f"manipulator: must be a Manipulator, got {type(manipulator).__name__}")
    if manipulator.has_compliant_joints:
        model = linearize_compliant(manipulator, joint_moments=joint_moments)
    else:
        model = linearize_ideal(manipulator, joint_moments=joint_moments)
    return add_rotors(model)


def transfer_matrix(manipulator: Manipulator, frequency_hz, **kwargs) -> FrequencyResponse:
    """Shortcut: ``linearize(manipulator).transfer_matrix(frequency_hz, **kwargs)``.

    Parameters
    ----------
    manipulator : Manipulator
        The model description.
    frequency_hz : array_like
        Frequencies (Hz), > 0.
    **kwargs
        Passed to :meth:`LinearModel.transfer_matrix`.

    Returns
    -------
    FrequencyResponse
    """
    return linearize(manipulator).transfer_matrix(frequency_hz, **kwargs)


def natural_frequencies(manipulator: Manipulator) -> np.ndarray:
    """Shortcut: sorted undamped natural frequencies (Hz) of a manipulator.

    Parameters
    ----------
    manipulator : Manipulator
        The model description.

    Returns
    -------
    ndarray
    """
    return linearize(manipulator).natural_frequencies()


__all__ = ["FrequencyResponse", "LinearModel", "LinearSystem", "ModalForm", "Modes", "linearize",
           "linearize_compliant", "linearize_ideal", "natural_frequencies", "transfer_matrix"]
