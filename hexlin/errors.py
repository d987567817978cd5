"""The one exception family of hexlin."""


class ModelError(ValueError):
    """A model description (or a command-line value) is invalid.

    The message names the offending field, the bad value and what would be valid,
    for example ``strut.k: must be a finite number > 0, got -5.0``.
    """
