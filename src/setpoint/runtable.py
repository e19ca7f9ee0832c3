"""A study's runs as a table, one row a run, written chunk by chunk (``sweep --out``).

CSV always: every tool a study's user loads results into (pandas, polars,
DuckDB, R, MATLAB's readtable, a spreadsheet) reads it with no extra package,
and it is written a row at a time with the standard library.  Parquet when the
file name ends in ``.parquet`` and pyarrow is installed: typed columns, a
tenth of the size and fast to load for 10⁶ runs in pandas/polars/DuckDB; one
row group per chunk, so it is streamed too.  The columns mirror the JSON
document's keys: ``index``, ``label``, ``parameters.NAME``, ``ok``, ``message``,
``failed_at``, the step figures and ``meets`` (closed loop), ``t_end``,
``final.STATE`` and ``max_abs.STATE``; a value a run does not have is empty.
Names reach the file only through the csv module's quoting (or Parquet's
column names, which are data).
"""

from __future__ import annotations

import contextlib
import csv
import math
from pathlib import Path

import numpy as np

from ._files import open_atomic
from .errors import SetpointError
from .sim.study import FIGURES, ChunkResult


def columns(parameters: list[str], states: tuple[str, ...], closed_loop: bool) -> list[str]:
    cols = ["index", "label", *(f"parameters.{p}" for p in parameters), "ok", "message",
            "failed_at"]
    if closed_loop:
        cols += [*FIGURES, "meets"]
    cols += ["t_end", *(f"final.{s}" for s in states), *(f"max_abs.{s}" for s in states)]
    return cols


def _rows(res: ChunkResult, parameters: list[str], closed_loop: bool):
    """The chunk's finished runs as lists of Python values (None: no value)."""
    for i in np.flatnonzero(res.finished):
        run, ok = res.runs[i], bool(res.ok[i])
        row = [res.start + int(i), run.label, *(run.parameters.get(p) for p in parameters),
               ok, None if ok else res.message[i], _value(res.failed_at[i])]
        if closed_loop:
            row += [(bool(res.figures[k][i]) if k == "settled" else _value(res.figures[k][i]))
                    if ok else None for k in FIGURES]
            row.append(bool(res.meets[i]) if ok else None)
        has = bool(res.samples[i])
        row.append(float(res.t_end[i]) if has else None)
        for block in (res.final[i], res.max_abs[i]):
            row += [float(v) if has else None for v in block]
        yield row


def _value(v) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


class RunTable:
    """Write with ``add(chunk)`` inside ``with RunTable(...)``; the file appears (atomically,
    never over a user's file without ``force``) when the block ends."""

    def __init__(self, path: str | Path, parameters: list[str], states: tuple[str, ...],
                 closed_loop: bool, *, force: bool = False):
        self.path, self.force = Path(path), force
        self.parameters, self.closed_loop = list(parameters), closed_loop
        self.columns = columns(self.parameters, states, closed_loop)
        self.parquet = self.path.suffix.lower() == ".parquet"
        if self.parquet:
            try:
                import pyarrow  # noqa: F401
            except ImportError:
                raise SetpointError(f"{self.path.name}: writing Parquet needs pyarrow",
                                    hint="pip install pyarrow, or give a .csv name") from None
        self._stack = contextlib.ExitStack()

    def __enter__(self) -> "RunTable":
        fh = self._stack.enter_context(open_atomic(self.path, "wb" if self.parquet else "w",
                                                   force=self.force))
        if self.parquet:
            self._writer = None
            self._fh = fh
        else:
            self._writer = csv.writer(fh)
            self._writer.writerow(self.columns)
        return self

    def add(self, res: ChunkResult) -> None:
        rows = list(_rows(res, self.parameters, self.closed_loop))
        if not self.parquet:
            self._writer.writerows(["" if v is None else repr(v) if isinstance(v, float) else v
                                    for v in row] for row in rows)
            return
        import pyarrow as pa
        import pyarrow.parquet as pq
        table = pa.table({c: [row[j] for row in rows] for j, c in enumerate(self.columns)},
                         schema=self._schema(pa))
        if self._writer is None:
            self._writer = pq.ParquetWriter(self._fh, table.schema)
        self._writer.write_table(table)

    def _schema(self, pa):
        kinds = {"index": pa.int64(), "label": pa.string(), "ok": pa.bool_(),
                 "message": pa.string(), "settled": pa.bool_(), "meets": pa.bool_()}
        return pa.schema([(c, kinds.get(c, pa.float64())) for c in self.columns])

    def __exit__(self, *exc) -> None:
        if self.parquet and self._writer is None and exc[0] is None:
            import pyarrow.parquet as pq
            import pyarrow as pa
            self._writer = pq.ParquetWriter(self._fh, self._schema(pa))
        if self.parquet and self._writer is not None:
            self._writer.close()
        self._stack.__exit__(*exc)
