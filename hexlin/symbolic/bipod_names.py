"""The bipod's parameter names, SI units and descriptions, importable without SymPy or
NumPy.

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

#: How the shear dominance frequency of :func:`hexlin.studies.plateau.bipod_report` is
#: defined.
SHEAR_DOMINANCE_DEFINITION = (
    "largest frequency at which |TF_shear| = |TF_ideal|, TF_ideal being the massless-strut "
    "1-DOF bipod with the same k and c; above it the shear reaction alone exceeds the whole "
    "force an ideal bipod would transmit")


#: What each bipod parameter is.
PARAMETER_DESCRIPTIONS = {
    "L": "strut length, pin to base joint",
    "k": "axial stiffness",
    "c": "axial viscous damping",
    "eta_t": "top-piece CM, fraction of L from the base joint",
    "m_t": "top-piece mass",
    "I_t": "top-piece transverse inertia about its CM",
    "eta_b": "bottom-piece CM, fraction of L from the base joint",
    "m_b": "bottom-piece mass",
    "I_b": "bottom-piece transverse inertia about its CM",
    "m_p": "payload mass",
}
