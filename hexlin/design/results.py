"""The results table of a design evaluation: named numpy columns, one row per design."""

from __future__ import annotations

import numpy as np

from ..errors import ModelError


def require(module: str):
    """Import an optional dependency of the ``design`` extra, or a one-line ModelError.

    Parameters
    ----------
    module : str
        ``"pyarrow"``, ``"pyarrow.parquet"``, ``"pandas"`` or ``"pymoo"``.

    Returns
    -------
    module
    """
    from ..results.frames import optional_module
    return optional_module(module, "hexlin.design")


class DesignTable:
    """Columns of equal length, in order: parameters, ``valid``, ``reason``, metrics.

    ``table["isotropy"]`` is a numpy array; ``table.to_pandas()`` a DataFrame.

    Parameters
    ----------
    columns : dict
        Column name -> 1-D array, all of the same length.
    """

    def __init__(self, columns: dict):
        self._columns = {name: np.asarray(v) for name, v in columns.items()}
        lengths = {len(v) for v in self._columns.values()}
        if len(lengths) > 1:
            raise ModelError(f"columns: must have equal lengths, got {sorted(lengths)}")

    @property
    def columns(self) -> list:
        """Column names in order."""
        return list(self._columns)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self._columns[name]
        except KeyError:
            raise KeyError(f"{name!r}: no such column; columns: "
                           + ", ".join(self._columns)) from None

    def __contains__(self, name) -> bool:
        return name in self._columns

    def __len__(self) -> int:
        return len(next(iter(self._columns.values()))) if self._columns else 0

    def __repr__(self) -> str:
        return f"DesignTable({len(self)} designs, {len(self._columns)} columns)"

    def rows(self, index) -> DesignTable:
        """The table restricted to some rows.

        Parameters
        ----------
        index : array_like of int or bool
            Rows to keep.

        Returns
        -------
        DesignTable
        """
        return DesignTable({k: v[index] for k, v in self._columns.items()})

    def to_dict(self) -> dict:
        """Column name -> numpy array (the table's own arrays)."""
        return dict(self._columns)

    def to_pandas(self):
        """The table as a pandas DataFrame (needs pandas).

        Returns
        -------
        pandas.DataFrame
        """
        pd = require("pandas")
        return pd.DataFrame(self._columns)

    def to_arrow(self):
        """The table as a pyarrow Table (needs pyarrow).

        Returns
        -------
        pyarrow.Table
        """
        pa = require("pyarrow")
        return pa.table({k: (v.astype(str) if v.dtype == object else v)
                         for k, v in self._columns.items()})

    @classmethod
    def concat(cls, tables) -> DesignTable:
        """Rows of several tables with the same columns, in order.

        Parameters
        ----------
        tables : sequence of DesignTable

        Returns
        -------
        DesignTable
        """
        tables = list(tables)
        if not tables:
            return cls({})
        return cls({k: np.concatenate([t[k] for t in tables]) for k in tables[0].columns})

    @classmethod
    def from_arrow(cls, table) -> DesignTable:
        """A DesignTable from a pyarrow Table.

        Parameters
        ----------
        table : pyarrow.Table

        Returns
        -------
        DesignTable
        """
        cols = {}
        for name in table.column_names:
            col = table.column(name)
            try:
                cols[name] = col.to_numpy()
            except Exception:  # strings
                cols[name] = np.array(col.to_pylist(), dtype=object)
            if cols[name].dtype.kind in "OUT":
                cols[name] = np.array(col.to_pylist(), dtype=object)
        return cls(cols)


__all__ = ["DesignTable", "require"]
