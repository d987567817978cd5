"""The isolator on a structure: :func:`couple` reads the structure and builds the
:class:`~hexlin.engines.coupled.CoupledSystem` (the coupling itself, beside the engines),
:func:`truncation_error` judges a truncated structure against a reference.
"""

from __future__ import annotations

import numpy as np

from ..engines.coupled import (COUPLED_INPUTS, COUPLED_OUTPUTS, ENERGY_GROUPS,  # noqa: F401
                               CoupledModes, CoupledSystem, oscillatory_poles)
from ..errors import ModelError
from ..results import FrequencyResponse
from .description import Structure, load_structure  # noqa: F401


def truncation_error(model, structure, reference, frequency_hz, inputs="payload_wrench",
                     outputs="base_wrench") -> np.ndarray:
    """How far a (truncated) structure's coupled H is from a reference's, per frequency.

    The error at each frequency is ``max_ij |H_ij - H_ref,ij| / max_j |H_ref,ij|``: each
    output row scaled by its own largest entry (the outputs differ in units), the worst
    row. Use it to decide how many modes a modal structure needs, with or without its
    residual flexibility, against the matrices it came from (or a measured FRF set).

    Parameters
    ----------
    model : hexlin.LinearModel
        The isolator.
    structure : Structure, FRFStructure or path-like
        The structure to judge.
    reference : Structure, FRFStructure, path-like or FrequencyResponse
        The one taken as exact, with the same signals (or its coupled H on
        ``frequency_hz``, computed once for several structures).
    frequency_hz : array_like
        Frequencies (Hz), > 0.
    inputs, outputs : str or sequence of str
        Groups or single signals (see :class:`CoupledSystem`).

    Returns
    -------
    ndarray, shape (len(frequency_hz),)

    Examples
    --------
    >>> import hexlin, numpy as np
    >>> from hexlin.structure import truncation_error
    >>> from hexlin.structure.examples import panel, panel_modal
    >>> iso = hexlin.linearize(hexlin.preset("hexapod2").with_bc("pin-pin"))
    >>> f = np.logspace(0, 2, 50)
    >>> bare = truncation_error(iso, panel_modal(20), panel(), f).max()
    >>> with_residual = truncation_error(iso, panel_modal(20, residual=True), panel(), f).max()
    >>> bool(with_residual < bare / 10)
    True
    """
    H = couple(model, structure).transfer_matrix(frequency_hz, inputs=inputs,
                                                        outputs=outputs)
    if isinstance(reference, FrequencyResponse):
        ref = reference
        if ref.H.shape[0] != len(H.frequency_hz) or not np.allclose(
                ref.frequency_hz, H.frequency_hz, rtol=1e-12, atol=0):
            raise ModelError("reference: its frequencies are not frequency_hz")
    else:
        ref = couple(model, reference).transfer_matrix(frequency_hz, inputs=inputs,
                                                               outputs=outputs)
    if H.inputs != ref.inputs or H.outputs != ref.outputs:
        raise ModelError("reference: its signals differ from the structure's (outputs "
                         f"{', '.join(ref.outputs)} against {', '.join(H.outputs)})")
    scale = np.abs(ref.H).max(axis=2, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        error = np.where(scale > 0, np.abs(H.H - ref.H) / scale, 0.0)
    return error.max(axis=(1, 2))


def couple(model, structure, inputs=None, outputs=None,
           beyond_frf: str = "error") -> CoupledSystem:
    """The isolator ``model`` standing on ``structure``.

    Parameters
    ----------
    model : hexlin.LinearModel
        From :func:`hexlin.linearize`.
    structure : Structure, FRFStructure or path-like
        A structure or a structure TOML file.
    inputs, outputs : str or sequence of str, optional
        The system's default plant (:class:`~hexlin.engines.coupled.CoupledSystem`).
    beyond_frf : {"error", "zero"}
        Frequencies outside an frf structure's grid: refused or H = 0.

    Returns
    -------
    CoupledSystem

    Examples
    --------
    >>> import hexlin, numpy as np
    >>> from hexlin.structure import couple, rigid
    >>> panel = rigid(mass=50.0, inertia=[2.0, 2.0, 3.0], cm=[0.0, 0.0, -0.3])
    >>> T = couple(hexlin.linearize(hexlin.preset("hexapod2")), panel).transfer_matrix(
    ...     [10.0], outputs="structure_acceleration")
    >>> T.H.shape
    (1, 6, 6)
    """
    return CoupledSystem(model, load_structure(structure), inputs=inputs, outputs=outputs,
                         beyond_frf=beyond_frf)


# COUPLED_INPUTS ... oscillatory_poles stay importable from here (documented where they
# live, hexlin.engines.coupled); this module's own are:
__all__ = ["couple", "truncation_error"]
