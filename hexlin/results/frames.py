"""The optional dependencies of the result tables (pandas, pyarrow, pymoo: the ``design``
extra), imported when a method needs one."""

from __future__ import annotations

import importlib

from ..errors import ModelError


def optional_module(module: str, who: str):
    """Import an optional dependency of the ``design`` extra, or a one-line ModelError.

    Parameters
    ----------
    module : str
        ``"pandas"``, ``"pyarrow"``, ``"pyarrow.parquet"`` or ``"pymoo"``.
    who : str
        What needs it (``Budget.to_dataframe``, ``hexlin.design``), named in the message.

    Returns
    -------
    module
    """
    try:
        return importlib.import_module(module)
    except ImportError:
        top = module.split(".")[0]
        raise ModelError(f"{top}: not installed; {who} needs it: "
                         'pip install "hexlin[design]"') from None
