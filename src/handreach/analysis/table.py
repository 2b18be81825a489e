"""``Table``: the columnar table every result is given as (learning curves, per-reach rows)."""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from ..errors import HandreachError


class Table(dict):
    """A columnar table: column name -> 1-D numpy array, all of one length.

    A ``dict`` of columns underneath, so ``pandas.DataFrame(table)`` works as it
    does for any dict of columns, and so do ``table["success"]`` and ``list(table)``
    (the column names, in file order). As for a data frame, ``len(table)`` is the
    number of rows (also ``table.n_rows``), and a table is true when it has rows;
    the columns are ``table.columns``.

    Parameters
    ----------
    columns : mapping of str to array_like
        The columns, in order. Each becomes a 1-D numpy array; all must have the
        same length.

    Raises
    ------
    HandreachError
        If a column is not one-dimensional or the columns differ in length.
    """

    def __init__(self, columns=()):
        arrays = {str(name): np.asarray(values) for name, values in dict(columns).items()}
        lengths = {name: a.shape[0] if a.ndim == 1 else None for name, a in arrays.items()}
        flat = [name for name, n in lengths.items() if n is None]
        if flat:
            raise HandreachError(f"table column(s) {', '.join(flat)}: must be one-dimensional")
        if len(set(lengths.values())) > 1:
            raise HandreachError(f"table columns differ in length: "
                                 f"{', '.join(f'{k}={v}' for k, v in lengths.items())}")
        super().__init__(arrays)

    @classmethod
    def from_rows(cls, rows, columns=None) -> "Table":
        """A table from a list of row dicts (e.g. the per-reach rows of an evaluation).

        Parameters
        ----------
        rows : list of dict
            One dict per row, all with the same keys.
        columns : sequence of str, optional
            Column order; defaults to the keys of the first row.

        Returns
        -------
        Table
        """
        rows = list(rows)
        columns = list(columns if columns is not None else (rows[0] if rows else ()))
        return cls({c: _column([r[c] for r in rows]) for c in columns})

    @classmethod
    def read_csv(cls, path) -> "Table":
        """Read a CSV with a header line; each column becomes ints, floats or strings.

        A column is integer when every cell is a whole number, float when every
        cell parses as a float (``nan`` included), and text otherwise.

        Parameters
        ----------
        path : str or os.PathLike
            The CSV file (e.g. a run's ``learning.csv``).

        Returns
        -------
        Table

        Raises
        ------
        HandreachError
            If the file cannot be read, has no header, or a line has the wrong
            number of cells.
        """
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise HandreachError(f"{path}: cannot read ({getattr(exc, 'strerror', None) or exc})") from None
        lines = list(csv.reader(text.splitlines()))
        if not lines or not lines[0]:
            raise HandreachError(f"{path}: empty (expected a header line)")
        header, records = lines[0], [r for r in lines[1:] if r]
        for number, record in enumerate(records, start=2):
            if len(record) != len(header):
                raise HandreachError(f"{path}: line {number} has {len(record)} cells; the header has {len(header)}")
        return cls({name: _column([r[i] for r in records], parse=True) for i, name in enumerate(header)})

    @property
    def columns(self) -> tuple:
        """The column names, in order."""
        return tuple(self)

    @property
    def n_rows(self) -> int:
        """The number of rows."""
        return next(iter(self.values())).shape[0] if dict.__len__(self) else 0

    def __len__(self) -> int:
        return self.n_rows

    def __bool__(self) -> bool:
        return self.n_rows > 0

    def row(self, index: int) -> dict:
        """One row as a dict of Python scalars.

        Parameters
        ----------
        index : int
            Row number, from 0 (negative counts from the end).

        Returns
        -------
        dict
        """
        return {name: values[index].item() for name, values in self.items()}

    def to_pandas(self):
        """The table as a ``pandas.DataFrame`` (needs pandas).

        Returns
        -------
        pandas.DataFrame

        Raises
        ------
        HandreachError
            If pandas is not installed.
        """
        try:
            import pandas
        except ImportError:
            raise HandreachError("to_pandas needs pandas: pip install pandas "
                                 "(or use the table as a dict of numpy arrays)") from None
        return pandas.DataFrame(self)

    to_dataframe = to_pandas

    def __repr__(self):
        return f"Table({self.n_rows} rows; columns: {', '.join(self)})"


def _column(cells, parse=False) -> np.ndarray:
    """Cells as an int, float or str array (CSV text is parsed when ``parse``)."""
    if not parse:
        return np.asarray(cells)
    for kind in (int, float):
        try:
            return np.array([kind(c) for c in cells], dtype=kind)
        except ValueError:
            continue
    return np.array(cells, dtype=str)
