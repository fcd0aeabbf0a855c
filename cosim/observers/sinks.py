"""Streaming result files: rows are appended chunk by chunk while the run goes on.

Both sinks write a ``time`` column followed by one column per recorded signal named
``participant.variable``. A chunk is on disk (flushed) as soon as :meth:`write` returns, so a run
that fails keeps every step recorded before the failure.

CSV: floats with ``repr`` precision (round-trip exact), integers exactly (UInt64 max included),
booleans as ``true`` / ``false``, binaries as hexadecimal, and when the file has String or Binary
columns every text field quoted (``csv.QUOTE_NONNUMERIC``), so pandas reads them back
(:func:`cosim.report.results.read_results` applies the types of run.json). Parquet: each column
of its FMI type's native type (int8 .. uint64, float32 / float64, bool, string, binary).
"""

from __future__ import annotations

import csv
from collections.abc import Mapping
from pathlib import Path
from typing import Protocol

from cosim.master.values import FMI_TYPES


class ResultSink(Protocol):
    path: Path

    def write(self, block) -> None: ...

    def close(self) -> None: ...


def _text_of(fmi_type: str):
    kind = FMI_TYPES.get(fmi_type, FMI_TYPES["Float64"]).kind
    if kind == "Boolean":
        return lambda v: "" if v is None else ("true" if v else "false")
    if kind == "Binary":
        return lambda v: "" if v is None else bytes(v).hex()
    if kind == "String":
        return lambda v: "" if v is None else v
    return None  # numbers: written as they are (ints exactly, floats with repr)


class CsvSink:
    """CSV with a header row (see the module docstring for the formats)."""

    def __init__(self, path: Path, columns: list[str], types: Mapping[str, str] | None = None):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        types = dict(types or {})
        self._convert = [(i, _text_of(types.get(c, "Float64"))) for i, c in enumerate(columns)]
        self._convert = [(i, f) for i, f in self._convert if f is not None]
        texts = any(FMI_TYPES.get(types.get(c, "Float64"), FMI_TYPES["Float64"]).kind in ("String", "Binary")
                    for c in columns)
        self._stream = open(self.path, "w", newline="")
        self._writer = csv.writer(self._stream, quoting=csv.QUOTE_NONNUMERIC if texts else csv.QUOTE_MINIMAL)
        self._writer.writerow(columns)
        self._stream.flush()

    def write(self, block) -> None:
        rows = block.rows()
        if self._convert:
            for row in rows:
                for i, convert in self._convert:
                    row[i] = convert(row[i])
        self._writer.writerows(rows)
        self._stream.flush()

    def close(self) -> None:
        if not self._stream.closed:
            self._stream.close()


class ParquetSink:
    """Parquet with one row group per chunk (pyarrow); the file is valid after :meth:`close`.

    A Parquet file's footer is written on close, so the sink is closed in every case, including
    a failed run (the :class:`~cosim.observers.Recorder` does that).
    """

    def __init__(self, path: Path, columns: list[str], types: Mapping[str, str] | None = None):
        import pyarrow as pa
        import pyarrow.parquet as pq

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._pa = pa
        self._columns = columns
        types = dict(types or {})
        self._types = [getattr(pa, FMI_TYPES.get(types.get(c, "Float64"), FMI_TYPES["Float64"]).arrow)()
                       for c in columns]
        self._schema = pa.schema(list(zip(columns, self._types)))
        self._writer = pq.ParquetWriter(self.path, self._schema)

    def write(self, block) -> None:
        arrays = []
        for (lane, j), arrow_type in zip(block.layout, self._types):
            data = block.real[:, j] if lane == "real" else block.values[j]
            arrays.append(self._pa.array(data, type=arrow_type))
        self._writer.write_table(self._pa.Table.from_arrays(arrays, schema=self._schema))

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None
