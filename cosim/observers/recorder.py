"""The recorder: selected outputs after every step, in memory and streamed to result files.

Real columns (``time`` and every Float64 / Float32 output) are collected in fixed-size float64
chunks; the columns of every other type (integers of any width, booleans, enumerations, strings,
binaries) in lists of exact Python values, so an Int64 or UInt64 keeps all its digits. Each full
chunk is handed to the sinks as a :class:`Block`, and the partial last chunk when the run ends
(successfully or not). :meth:`Recorder.frame` returns every row as a pandas DataFrame with a
``time`` column and one column per signal, each of its type's dtype.

Rows mean "the values at this time": the row at ``t_k`` holds every output valid from ``t_k`` on,
a plant's (or source's) outputs at ``t_k`` and a sampled controller's command computed at ``t_k``
and held over ``[t_k, t_{k+1})``, the first row included (:func:`sampled_participants`). Such a
command is published after the controller's step from ``t_k``, with the plant values of
``t_{k+1}``: the recorder keeps the newest row back until the next one brings its command and
moves those columns one row earlier. The row at the stop time, where nothing is decided, repeats
the last command; the last row of a run that failed or was stopped there has NaN in those (Real)
columns instead: no command was computed at that time.

Memory stays flat however long the run: with a ``memory_budget`` (the runner sets
:data:`MEMORY_BUDGET` when results go to files) the chunks written out are kept in memory only
while they fit in it; past it they are dropped (:attr:`Recorder.spilled`) and whoever needs every
row reads it from the result files (:func:`cosim.report.results.read_results`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from cosim.master.algorithm import FixedStepAlgorithm
from cosim.master.connections import split_signal
from cosim.master.participant import sampled_participants
from cosim.master.shield import shielded
from cosim.master.values import FMI_TYPES
from cosim.observers.sinks import ResultSink

MEMORY_BUDGET = 2 * 2**20  # bytes of written rows kept in memory beside the result files
_VALUE_BYTES = 40  # what a Python int / bool / str of a value column costs, roughly, per row


class RowsOnDiskError(RuntimeError):
    """The rows outgrew the recorder's memory budget: they are in the result files only."""


@dataclass
class Block:
    """Rows of a chunk: ``real`` (rows x real columns, ``time`` first) and, per value column, its
    values; ``layout`` says for every column, in order, ("real", j) or ("value", j)."""

    real: np.ndarray
    values: list[list]
    layout: list[tuple[str, int]]

    def __len__(self) -> int:
        return len(self.real)

    def rows(self) -> list[list]:
        """The rows with the columns in order (values as they are)."""
        real_rows = self.real.tolist()
        if not self.values:
            return real_rows
        columns = [(self.values[j] if lane == "value" else None, j) for lane, j in self.layout]
        return [[col[i] if col is not None else real_rows[i][j] for col, j in columns]
                for i in range(len(real_rows))]


class Recorder:
    """Records ``time`` and the given ``participant.variable`` outputs after every step.

    ``types`` maps a signal to its FMI type (default Float64); see the module docstring.
    """

    def __init__(self, algorithm: FixedStepAlgorithm, signals: Sequence[str],
                 sinks: Sequence[ResultSink] = (), chunk_rows: int = 500, types: Mapping[str, str] | None = None,
                 aliases: Mapping[str, str] | None = None):
        aliases = dict(aliases or {})  # column -> the signal it shows (an SSP system's outputs)
        signals = [*signals, *aliases]
        self._sources_of = {column: aliases.get(column, column) for column in signals}
        self.columns = ["time", *signals]
        types = dict(types or {})
        self.types = {"time": "Float64", **{s: types.get(s, types.get(aliases.get(s, s), "Float64")) for s in signals}}
        self.sinks = list(sinks)
        self.chunk_rows = chunk_rows
        self._algorithm = algorithm
        self._signals = list(signals)
        self.layout: list[tuple[str, int]] = []
        n_real = n_value = 0
        for column in self.columns:
            if FMI_TYPES.get(self.types[column], FMI_TYPES["Float64"]).kind == "Real":
                self.layout.append(("real", n_real))
                n_real += 1
            else:
                self.layout.append(("value", n_value))
                n_value += 1
        self._chunks: list[Block] = []
        self.memory_budget: int | None = None  # None: keep every row in memory
        self.spilled = False  # rows were dropped from memory (they are in the result files)
        self._kept_bytes = 0
        self._row_bytes = 8 * n_real + _VALUE_BYTES * n_value
        self._chunk = np.empty((chunk_rows, n_real))
        self._value_chunk: list[list] = [[] for _ in range(n_value)]
        self._fill = 0
        # Columns of sampled controllers: the row at t_k shows the command computed at t_k, i.e.
        # the value published after the step that starts at t_k (one row later); the other
        # columns (plant states, sources) are taken at t_k.
        sampled = sampled_participants(algorithm)
        shifted = [j for j, column in enumerate(self.columns)
                   if column != "time" and split_signal(self._sources_of[column], algorithm.names)[0] in sampled]
        self._shift_real = [self.layout[j][1] for j in shifted if self.layout[j][0] == "real"]
        self._shift_value = [self.layout[j][1] for j in shifted if self.layout[j][0] == "value"]
        self._held: tuple[np.ndarray, list] | None = None  # the last row, until the next one gives its sampled values
        self._sources: list[tuple[np.ndarray, int]] = []
        self._value_sources: list[tuple[list, int]] = []
        self.rows = 0

    def _bind(self) -> None:
        algorithm = self._algorithm
        real, value = self.chunk_columns()
        self._sources = [(algorithm.published(participant), index) for participant, index in real]
        self._value_sources = [(algorithm.published_values(participant), index) for participant, index, _ in value]

    # -- the compiled stepping loop writes rows into the chunk (cosim.master.compiled) -----------

    def chunk_columns(self) -> tuple[list[tuple[str, int]], list[tuple[str, int, str]]]:
        """The sources of the chunk's columns after ``time``: Real ones as ``(participant, index of
        its published Real outputs)``, the others as ``(participant, index of its other outputs,
        FMI type)``, each in column order."""
        algorithm = self._algorithm
        real, value = [], []
        for column in self._signals:
            participant, variable = split_signal(self._sources_of[column], algorithm.names)
            lane, index = algorithm.participants[participant].buffers.output_slot(variable)
            if lane == "real":
                real.append((participant, index))
            else:
                value.append((participant, index, self.types[column]))
        return real, value

    def chunk_buffer(self) -> np.ndarray:
        """The Real chunk (rows x (1 + Real signals), ``time`` first) that rows are written into."""
        return self._chunk

    @property
    def chunk_fill(self) -> int:
        """Rows of the chunk filled so far."""
        return self._fill

    def take_rows(self, count: int, value_columns: list[list]) -> None:
        """``count`` rows were written into the chunk after the filled ones; ``value_columns`` holds
        their values of the other columns (as Python values). Writes the chunk out when it is full."""
        for column, values in zip(self._value_chunk, value_columns):
            column.extend(values)
        self._fill += count
        self.rows += count
        if self._fill >= self.chunk_rows:
            self._flush()

    def _record(self, time: float) -> None:
        row = self._chunk[self._fill]
        row[0] = time
        for j, (values, index) in enumerate(self._sources, start=1):
            row[j] = values[index]
        if self._value_sources:
            for column, (values, index) in zip(self._value_chunk, self._value_sources):
                column.append(values[index])
        self._fill += 1
        self.rows += 1
        if self._fill == self.chunk_rows:
            self._flush()

    def _shifted(self, final: bool, unfinished: bool = False) -> tuple[np.ndarray, list[list]]:
        """The chunk's rows with the sampled columns moved one row earlier: ``[held] + chunk``
        minus its last row, which is held for the next chunk (``final``: emitted, repeating the
        last command; ``unfinished``: a run that failed or was stopped, whose controllers decided
        nothing at that row: NaN in its sampled Real columns)."""
        real = self._chunk[: self._fill].copy()
        values = self._value_chunk
        if not self._shift_real and not self._shift_value:
            return real, values
        if self._held is not None:
            real = np.concatenate([self._held[0][None, :], real])
            values = [[held, *column] for held, column in zip(self._held[1], values)]
        if len(real) > 1:
            real[:-1, self._shift_real] = real[1:, self._shift_real]
            for j in self._shift_value:
                values[j][:-1] = values[j][1:]
        if final:
            self._held = None
            if unfinished and len(real):
                real[-1, self._shift_real] = np.nan
            return real, values
        self._held = (real[-1].copy(), [column[-1] for column in values])
        return real[:-1], [column[:-1] for column in values]

    def _flush(self, final: bool = False, unfinished: bool = False) -> None:
        if self._fill == 0 and not (final and self._held is not None):
            return
        first = None
        with shielded():  # an interrupt waits until every sink has the chunk
            real, values = self._shifted(final, unfinished)
            self._fill = 0
            self._value_chunk = [[] for _ in self._value_chunk]
            if not len(real):
                return
            block = Block(real, values, self.layout)
            self._keep(block)
            for sink in self.sinks:  # every sink gets the chunk, even if another one fails
                try:
                    sink.write(block)
                except Exception as exc:
                    first = first or exc
        if first is not None:
            raise first

    def _keep(self, block: Block) -> None:
        """Keep a written chunk in memory while the kept rows fit in the budget."""
        if self.spilled:
            return
        self._kept_bytes += len(block) * self._row_bytes
        if self.memory_budget is not None and self._kept_bytes > self.memory_budget:
            self._chunks.clear()
            self.spilled = True
            return
        self._chunks.append(block)

    def simulation_initialized(self, step: int, time: float) -> None:
        self._bind()
        self._record(time)

    def step_complete(self, step: int, time: float) -> None:
        self._record(time)

    def simulation_ended(self, error: BaseException | None) -> None:
        """Write the partial last chunk and close every sink (idempotent: a hard stop may call it
        from another thread); raises the first write error after closing them all."""
        first = None
        try:
            self._flush(final=True, unfinished=error is not None)
        except Exception as exc:
            first = exc
        for sink in self.sinks:
            try:
                sink.close()
            except Exception as exc:
                first = first or exc
        if first is not None and error is None:
            raise first

    def _blocks(self) -> list[Block]:
        if self.spilled:
            raise RowsOnDiskError(f"the {self.rows} rows outgrew the recorder's memory budget of "
                                  f"{self.memory_budget} bytes; read them from the result files")
        if not self._fill and self._held is None:
            return list(self._chunks)
        saved = (self._chunk[: self._fill].copy(), [list(c) for c in self._value_chunk], self._held)
        real, values = self._shifted(final=True)  # as if the run ended here; then restored
        self._chunk[: len(saved[0])], self._value_chunk, self._held = saved[0], saved[1], saved[2]
        return self._chunks + [Block(real, values, self.layout)]

    def array(self) -> np.ndarray:
        """All rows recorded so far (flushed and pending) of the Real columns as one array."""
        parts = [b.real for b in self._blocks()]
        if not parts:
            return np.empty((0, self._chunk.shape[1]))
        return np.concatenate(parts)

    def columns_data(self) -> dict[str, np.ndarray]:
        """All rows as column -> numpy array (each of its type's dtype), without pandas."""
        real = self.array()
        blocks = self._blocks()
        data = {}
        for column, (lane, j) in zip(self.columns, self.layout):
            if lane == "real":
                data[column] = real[:, j]
            else:
                values = [v for b in blocks for v in b.values[j]]
                data[column] = _typed_series(values, self.types[column])
        return data

    def frame(self):
        """All rows as a pandas DataFrame, each column of its type's dtype."""
        import pandas as pd

        return pd.DataFrame(self.columns_data(), columns=self.columns)


def _typed_series(values: list, fmi_type: str):
    """A column of exact values as numpy (integers, booleans) or object (strings, bytes) data."""
    dtype = FMI_TYPES[fmi_type].numpy
    if dtype == "object" or any(v is None for v in values):
        return np.array(values, dtype=object)
    return np.array(values, dtype=dtype)
