"""File formats, read and written as plain data: one module a format.

- :mod:`hexlin.io.files`: bounded reads of regular files, ``file = "..."`` references
  checked before they are read, and output files written all-or-nothing (JSON, ``.npz``,
  text, figures);
- :mod:`hexlin.io.toml`: TOML read as data (nothing is evaluated) and TOML values written;
- :mod:`hexlin.io.npz`: ``.npz`` archives' sizes checked from their headers;
- :mod:`hexlin.io.csv`: CSV tables (spectra) checked for shape;
- :mod:`hexlin.io.op4`: Nastran OUTPUT4 matrices (numpy only);
- :mod:`hexlin.io.uff`: Universal File Format records (pyuff), UFF 58 FRFs read and
  written, SI unit checks.

Layer 0 (beside ``errors``, ``conventions`` and ``kinematics``): every reader returns
plain data (dicts, arrays, lists of cells) and imports nothing of hexlin above
``errors``, so every layer may read files, and the objects a file describes
(:class:`~hexlin.description.model.Manipulator`, a
:class:`~hexlin.structure.base.Structure`, a budget's sources) are built by their own layer
from what these readers return: :func:`hexlin.description.toml.model_from_dict`,
:func:`hexlin.structure.description.structure_from_dict`,
:func:`hexlin.budget.sources.sources_from_dict`.
Importing this package loads none of its modules.
"""
