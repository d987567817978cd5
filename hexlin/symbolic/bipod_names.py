"""The bipod's parameter names and SI units, importable without SymPy or NumPy.

:mod:`hexlin.symbolic.bipod` re-exports them; the command line
``python -m hexlin.plateau`` builds its options from them, so that ``--help`` and
argument errors answer before SymPy is loaded.
"""

#: The bipod's parameters: the Table 2 strut fields and the payload mass.
PARAMETERS = ("L", "k", "c", "eta_t", "m_t", "I_t", "eta_b", "m_b", "I_b", "m_p")

#: Parameters that can be solved for in a lambda = 0 design (lambda depends on these).
DESIGN_PARAMETERS = ("L", "eta_t", "m_t", "I_t", "eta_b", "m_b", "I_b")

#: SI unit of every parameter (``-`` for the dimensionless eta).
UNITS = {"L": "m", "k": "N/m", "c": "N s/m", "eta_t": "-", "m_t": "kg", "I_t": "kg m^2",
         "eta_b": "-", "m_b": "kg", "I_b": "kg m^2", "m_p": "kg"}
