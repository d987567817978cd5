"""The budget's defaults and choices, importable without NumPy or SciPy (the command
line's parser shows them in ``--help`` before anything heavy is loaded)."""

#: Boundary-condition choices of :func:`hexlin.budget.budget` and ``--bc``.
BC_CHOICES = ("pin-slider", "pin-pin", "both", "model")
#: Default analysis band (Hz).
DEFAULT_BAND_HZ = (1.0, 1000.0)
#: Default number of log-spaced grid points over the band.
DEFAULT_POINTS = 2000
