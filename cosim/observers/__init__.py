"""Observers: they read values after each step and never write them."""

from cosim.observers.recorder import Recorder
from cosim.observers.sinks import CsvSink, ParquetSink, ResultSink

__all__ = ["Recorder", "CsvSink", "ParquetSink", "ResultSink"]
