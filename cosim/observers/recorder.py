"""The recorder: selected outputs after every step, in memory and streamed to result files."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cosim.master.algorithm import FixedStepAlgorithm
from cosim.observers.sinks import ResultSink


class Recorder:
    """Records ``time`` and the given ``participant.variable`` outputs after every step.

    Rows are collected in fixed-size numpy chunks; each full chunk is handed to the sinks, and
    the partial last chunk when the run ends (successfully or not). :meth:`frame` returns every
    row as a pandas DataFrame with a ``time`` column and one column per signal.
    """

    def __init__(self, algorithm: FixedStepAlgorithm, signals: Sequence[str],
                 sinks: Sequence[ResultSink] = (), chunk_rows: int = 500):
        self.columns = ["time", *signals]
        self.sinks = list(sinks)
        self.chunk_rows = chunk_rows
        self._algorithm = algorithm
        self._signals = list(signals)
        self._chunks: list[np.ndarray] = []
        self._chunk = np.empty((chunk_rows, len(self.columns)))
        self._fill = 0
        self._sources: list[tuple[np.ndarray, int]] = []
        self.rows = 0

    def _bind(self) -> None:
        algorithm = self._algorithm
        sources = []
        for signal in self._signals:
            participant, _, variable = signal.partition(".")
            names = algorithm.participants[participant].buffers.output_names
            sources.append((algorithm.published(participant), names.index(variable)))
        self._sources = sources

    def _record(self, time: float) -> None:
        row = self._chunk[self._fill]
        row[0] = time
        for j, (values, index) in enumerate(self._sources, start=1):
            row[j] = values[index]
        self._fill += 1
        self.rows += 1
        if self._fill == self.chunk_rows:
            self._flush()

    def _flush(self) -> None:
        if self._fill == 0:
            return
        block = self._chunk[: self._fill].copy()
        self._chunks.append(block)
        for sink in self.sinks:
            sink.write(block)
        self._fill = 0

    def simulation_initialized(self, step: int, time: float) -> None:
        self._bind()
        self._record(time)

    def step_complete(self, step: int, time: float) -> None:
        self._record(time)

    def simulation_ended(self, error: BaseException | None) -> None:
        try:
            self._flush()
        finally:
            for sink in self.sinks:
                sink.close()

    def array(self) -> np.ndarray:
        """All rows recorded so far (flushed and pending) as one array."""
        parts = self._chunks + ([self._chunk[: self._fill]] if self._fill else [])
        if not parts:
            return np.empty((0, len(self.columns)))
        return np.concatenate(parts)

    def frame(self):
        """All rows as a pandas DataFrame."""
        import pandas as pd

        return pd.DataFrame(self.array(), columns=self.columns)
