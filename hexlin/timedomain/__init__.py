"""Time-domain validation (Sec. 5.1): the nonlinear equations, ramped sines, steady state.

The linear transfer matrix is checked the way the paper does it: the full nonlinear
equations of motion are integrated under a smoothly ramped sinusoidal payload force or
torque, and the steady-state amplitude and phase of every base output are extracted
after the transient. The parts, in the order data flows through them:

- :mod:`.nonlinear`: the nonlinear Newton-Euler model (same symbolic source as the
  linear engines), :mod:`.compliant` the one of compliant joints;
- :mod:`.rotor_bodies`: rotors in those equations (gyrostats, rotors on bearings);
- :mod:`.backends`: the compiled and numpy back ends of the right-hand sides;
- :mod:`.signals`: the ramped sine and the steady-state fit;
- :mod:`.planning`: ramp time, run length and fitting window from the linear model;
- :mod:`.run`: one run (:func:`simulate`, :class:`RunOptions`);
- :mod:`.sweep`: many runs on any executor (:func:`validate`).
"""

from .compliant import CompliantNonlinearModel
from .models import nonlinear_model
from .nonlinear import NonlinearModel
from .planning import RunPlan, fit_rejection, plan_run, transient_bound
from .run import (DEFAULT_METHOD, DEFAULT_RTOL, SMALL_MOTION, Run, RunOptions, automatic_amplitude,
                  simulate, steady_start)
from .signals import ramped_sine, steady_state
from .sweep import ValidationResult, validate, validation_records

__all__ = ["CompliantNonlinearModel", "DEFAULT_METHOD", "DEFAULT_RTOL", "NonlinearModel", "Run",
           "RunOptions", "RunPlan", "SMALL_MOTION", "ValidationResult", "automatic_amplitude",
           "fit_rejection", "nonlinear_model", "plan_run", "ramped_sine", "simulate",
           "steady_start", "steady_state", "transient_bound", "validate", "validation_records"]
