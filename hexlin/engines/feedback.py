"""Decentralised active damping of the struts: the closed-loop plant of IFF or DVF.

Each strut's actuator (``strut_force``, between the two strut pieces, in parallel with
the spring and damper; > 0 pushes the pin away from the base) is driven from the
strut's own collocated sensor, with negative feedback ``u = -K(s) y``:

- ``"iff"``, integral force feedback: ``u_i = -(g_i / s) F_i``, ``F_i`` the strut's load
  cell (``strut_force_sensor``, > 0 in compression, the actuator's sense); ``g`` in rad/s.
  On massless struts it turns each strut's impedance ``k + c s`` into
  ``(k + c s) s / (s + g)``: a spring in series with a dashpot, which is why it damps
  every mode and removes the static stiffness.
- ``"dvf"``, direct velocity feedback: ``u_i = -g_i e_i'``, ``e_i'`` the strut's
  elongation rate (``strut_elongation_rate``); ``g`` in N s/m. It is a dashpot of ``g_i``
  in parallel with each strut.

The loop is closed with ``control.feedback`` on the model's state space
(:meth:`hexlin.engines.model.LinearModel.state_space`), so any of the plants' other
inputs and outputs stay available around it.

Examples
--------
>>> import hexlin
>>> from hexlin.engines.feedback import closed_loop
>>> model = hexlin.linearize(hexlin.preset("hexapod2"))
>>> damped = closed_loop(model, "iff", 40.0, inputs="payload_wrench",
...                      outputs="base_wrench")          # a control.StateSpace
>>> damped.ninputs, damped.noutputs
(6, 6)
"""

from __future__ import annotations

import numpy as np

from ..conventions import resolve_signals
from ..errors import ModelError, shown

#: The feedback laws: name -> (sensor group, unit of the gain).
LAWS = {"iff": ("strut_force_sensor", "rad/s"), "dvf": ("strut_elongation_rate", "N s/m")}


def _gains(gain, n: int) -> np.ndarray:
    """``gain`` as ``n`` finite values >= 0 (one for every strut, or one per strut)."""
    try:
        g = np.broadcast_to(np.asarray(gain, dtype=float), (n,)).copy()
    except (TypeError, ValueError):
        raise ModelError(f"gain: must be a number >= 0 or one per strut ({n}), got "
                         f"{shown(gain)}") from None
    if not np.all(np.isfinite(g) & (g >= 0)):
        raise ModelError(f"gain: must be finite and >= 0, got {g.tolist()}")
    return g


def closed_loop(model, law: str, gain, inputs="payload_wrench", outputs="base_wrench"):
    """The plant with decentralised strut feedback closed, as a python-control StateSpace.

    Parameters
    ----------
    model : LinearModel
        From :func:`hexlin.linearize` (ideal or compliant joints).
    law : {"iff", "dvf"}
        Integral force feedback or direct velocity feedback (see the module docstring).
    gain : float or array_like
        One gain for every strut or one per strut, >= 0: rad/s for IFF, N s/m for DVF.
        Zero gives the passive plant.
    inputs, outputs : str or sequence of str
        The channels of the closed-loop plant: any signal groups or single signals of
        the model except the loop's own ``strut_force`` (``docs/guide/signals.md``).

    Returns
    -------
    control.StateSpace
        States: the model's (``q, q'``, and for base motion the base's), then for IFF
        one integrator per strut (``strut<i>_iff``); named inputs and outputs.
    """
    import control

    if law not in LAWS:
        raise ModelError(f"law: must be one of {', '.join(LAWS)}, got {shown(law)}")
    n = model.n_links
    g = _gains(gain, n)
    ins = [x[2] for x in resolve_signals(inputs, n, "input")]
    outs = [x[2] for x in resolve_signals(outputs, n, "output")]
    actuators = [x[2] for x in resolve_signals("strut_force", n, "input")]
    if set(ins) & set(actuators):
        raise ModelError("inputs: the struts' actuators (strut_force) are the loop's own "
                         f"inputs, got {sorted(set(ins) & set(actuators))}")
    sensors = [x[2] for x in resolve_signals(LAWS[law][0], n, "output")]
    measured = outs + [x for x in sensors if x not in outs]
    plant = model.state_space(inputs=actuators + ins, outputs=measured)
    rows = [measured.index(x) for x in sensors]
    n_in, n_out = plant.ninputs, plant.noutputs
    pick = np.zeros((n, n_out))
    pick[np.arange(n), rows] = 1.0
    drive = np.zeros((n_in, n))
    drive[:n] = np.diag(g)
    if law == "iff":   # u = -(g / s) y_sensor: one integrator per strut
        controller = control.ss(np.zeros((n, n)), pick, drive, np.zeros((n_in, n_out)))
    else:              # u = -g y_sensor
        controller = control.ss(np.zeros((0, 0)), np.zeros((0, n_out)), np.zeros((n_in, 0)),
                                drive @ pick)
    loop = control.feedback(plant, controller)
    states = list(plant.state_labels) + ([f"strut{i + 1}_iff" for i in range(n)]
                                         if law == "iff" else [])
    m = len(outs)
    return control.ss(loop.A, loop.B[:, n:], loop.C[:m], loop.D[:m, n:], inputs=ins,
                      outputs=outs, states=states,
                      name=f"{model.manipulator.name} with {law.upper()}")
