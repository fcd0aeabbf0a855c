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
import os
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Protocol

from cosim.documents.outputs import make_folder, open_new
from cosim.errors import ResultsWriteError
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
        self._stream = open_new(self.path, "w", newline="")  # a link at the name is refused, not followed
        self._writer = csv.writer(self._stream, quoting=csv.QUOTE_NONNUMERIC if texts else csv.QUOTE_MINIMAL)
        self._good = 0  # the file's length after the last chunk that reached the disk whole
        self.rows = -1  # data rows that reached the file (the header is not counted)
        self._append([columns])

    def _append(self, rows: list[list]) -> None:
        if self._stream.closed:
            return  # broken by an earlier failed write: the file keeps its whole chunks
        try:
            self._writer.writerows(rows)
            self._stream.flush()
            self._good = self._stream.tell()
            self.rows += len(rows)  # the header row brings it to 0
        except OSError as exc:
            self._torn()
            raise ResultsWriteError(self.path, exc) from None

    def _torn(self) -> None:
        """After a failed write (disk full): cut the file back to its last whole chunk."""
        try:
            self._stream.close()
        except OSError:
            pass
        try:
            os.truncate(self.path, self._good)
        except OSError:
            pass

    def write(self, block) -> None:
        rows = block.rows()
        if self._convert:
            for row in rows:
                for i, convert in self._convert:
                    row[i] = convert(row[i])
        self._append(rows)

    def close(self) -> None:
        if not self._stream.closed:
            self._stream.close()

    def on_disk(self) -> tuple[str, int] | None:
        """``(file name, data rows in it)``, or None if the file is not there."""
        return (self.path.name, self.rows) if self.path.is_file() else None


PARTS_SUFFIX = ".parts"  # results.parquet.parts/: the chunks of a Parquet result until the run ends


class ParquetSink:
    """Parquet that survives a crash: every chunk is its own file while the run goes on.

    A Parquet file is readable only once its footer is written, at the end. So each chunk goes to
    ``results.parquet.parts/part-000000.parquet`` (written under a temporary name and renamed:
    a part is complete or absent). The chunks also stream, in row groups of about
    :data:`ROW_GROUP_BYTES`, into ``results.parquet.tmp``, which :meth:`close` finishes, renames to
    ``results.parquet`` and then removes the parts: memory holds one row group however long the
    run. After a crash (SIGKILL, a segfault) the parts folder remains with every full chunk:
    ``pandas.read_parquet("results.parquet.parts")`` reads it as one table, as does
    :func:`cosim.report.results.read_results`, and :func:`merge_parquet_parts` merges it.
    """

    def __init__(self, path: Path, columns: list[str], types: Mapping[str, str] | None = None):
        import pyarrow as pa
        import pyarrow.parquet as pq

        self.path = Path(path)
        self.parts = self.path.with_name(self.path.name + PARTS_SUFFIX)
        make_folder(self.parts, inside=self.path.parent)  # a link there is refused, not written through
        for stale in self.parts.glob("part-*"):
            stale.unlink()
        self._pa, self._pq = pa, pq
        self._columns = columns
        types = dict(types or {})
        self._types = [getattr(pa, FMI_TYPES.get(types.get(c, "Float64"), FMI_TYPES["Float64"]).arrow)()
                       for c in columns]
        self._schema = pa.schema(list(zip(columns, self._types)))
        self._count = 0
        self.rows = 0  # rows of the parts written whole
        self._closed = False
        self._group: list = []  # tables of the row group being collected
        self._group_rows = 0
        self._group_limit = max(1, ROW_GROUP_BYTES // (8 * max(1, len(columns))))
        self._stream_path = self.path.with_name(self.path.name + ".tmp")
        self._stream_file = open_new(self._stream_path, "wb")
        try:
            self._stream = pq.ParquetWriter(self._stream_file, self._schema)
        except OSError as exc:
            self._stream_file.close()
            raise ResultsWriteError(self._stream_path, exc) from None

    def _part(self, index: int) -> Path:
        return self.parts / f"part-{index:06d}.parquet"

    def write(self, block) -> None:
        arrays = []
        for (lane, j), arrow_type in zip(block.layout, self._types):
            data = block.real[:, j] if lane == "real" else block.values[j]
            arrays.append(self._pa.array(data, type=arrow_type))
        table = self._pa.Table.from_arrays(arrays, schema=self._schema)
        target = self._part(self._count)
        tmp = target.with_suffix(".tmp")
        try:
            with open_new(tmp, "wb") as stream:
                self._pq.write_table(table, stream)
            os.replace(tmp, target)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise ResultsWriteError(target, exc) from None
        self._count += 1
        self.rows += table.num_rows
        self._group.append(table)
        self._group_rows += table.num_rows
        if self._group_rows >= self._group_limit:
            self._write_group()

    def _write_group(self) -> None:
        if not self._group or self._stream is None:
            return
        try:
            self._stream.write_table(_concat(self._group))
        except OSError:  # the parts are complete: close() merges them instead
            self._stream = None
            self._stream_file.close()
        self._group, self._group_rows = [], 0

    def close(self) -> None:
        """Finish ``results.parquet`` from the stream, else merge the parts into it (the parts
        stay if that fails too)."""
        if self._closed:
            return
        self._closed = True
        self._write_group()
        stream, self._stream = self._stream, None
        if stream is not None:
            try:
                if self._count == 0:
                    stream.write_table(self._schema.empty_table())
                stream.close()
                self._stream_file.close()
                os.replace(self._stream_path, self.path)  # a rename replaces a link, never writes through it
                shutil.rmtree(self.parts, ignore_errors=True)
                return
            except OSError:
                pass
        self._stream_file.close()
        self._stream_path.unlink(missing_ok=True)
        merge_parquet_parts(self.path, self._schema)

    def on_disk(self) -> tuple[str, int] | None:
        """``(file name, data rows in it)``: results.parquet once closed, else its parts folder
        (a failed merge leaves the parts); None if neither holds a row or a schema."""
        if self.path.is_file() and not self.parts.is_dir():
            return self.path.name, self.rows
        if self.parts.is_dir() and self._count:
            return self.parts.name, self.rows
        return None


ROW_GROUP_BYTES = 2 * 2**20  # about this many bytes (8 per value) per row group of results.parquet
ROW_GROUP_ROWS = 65536  # rows per row group of a merged results.parquet


def _concat(tables: list):
    import pyarrow as pa

    return tables[0] if len(tables) == 1 else pa.concat_tables(tables)


def merge_parquet_parts(path: Path, schema=None) -> bool:
    """Merge ``<path>.parts/part-*.parquet`` in order into ``path`` and remove the parts folder;
    False if there is no parts folder. Used when a sink closes, and by ``cosim run --isolate``
    after the run's process died."""
    import pyarrow.parquet as pq

    path = Path(path)
    parts_dir = path.with_name(path.name + PARTS_SUFFIX)
    if parts_dir.is_symlink() or not parts_dir.is_dir():  # a link planted there is not ours to read or remove
        return False
    parts = sorted(parts_dir.glob("part-*.parquet"))
    if schema is None and parts:
        schema = pq.read_schema(parts[0])
    tmp = path.with_name(path.name + ".tmp")
    try:
        if schema is not None:
            with open_new(tmp, "wb") as stream, pq.ParquetWriter(stream, schema) as writer:
                batch, rows = [], 0
                for part in parts:  # row groups of about ROW_GROUP_ROWS rows, not one per chunk
                    with pq.ParquetFile(part) as reader:
                        table = reader.read().cast(schema)
                    batch.append(table)
                    rows += table.num_rows
                    if rows >= ROW_GROUP_ROWS:
                        writer.write_table(_concat(batch))
                        batch, rows = [], 0
                if batch or not parts:
                    writer.write_table(_concat(batch) if batch else schema.empty_table())
            os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise ResultsWriteError(path, exc) from None
    shutil.rmtree(parts_dir, ignore_errors=True)
    return True
