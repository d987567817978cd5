"""The isolator on a real structure (issue 15): structure descriptions and the coupling.

:mod:`hexlin.structure.description` reads what the base stands on (a rigid body on an
optional mount, mass, damping and stiffness matrices, from numpy, ``.npz`` or Nastran
OP4 files, :func:`~hexlin.io.op4.read_op4`, or modal data);
:mod:`hexlin.structure.frf` reads receptance FRFs (``.npz`` or UFF 58);
:mod:`hexlin.structure.reduction` reduces a (sparse) finite-element structure to its
lowest modes or its Craig-Bampton form;
:mod:`hexlin.structure.coupling` couples it to an isolator's linear model in the
frequency domain and in the time domain.
"""

from ..io.op4 import read_op4
from .convergence import check_modes, modal_truncation
from .coupling import CoupledModes, CoupledSystem, couple, truncation_error
from .description import (Structure, load_structure, matrices, modal, reduce, rigid,
                          structure_from_dict)
from .frf import FRFStructure, frf, read_uff58, write_uff58

__all__ = ["CoupledModes", "CoupledSystem", "FRFStructure", "Structure", "check_modes",
           "couple", "frf", "load_structure", "matrices", "modal", "modal_truncation",
           "read_op4", "reduce", "read_uff58", "rigid", "structure_from_dict", "truncation_error",
           "write_uff58"]
