"""Interrupts held inside a shielded section: a chunk of results reaches every sink or none."""

import os
import signal
import threading

import pytest

from cosim.master import shield


class Stop(BaseException):
    pass


@pytest.fixture
def holding_handler():
    """SIGUSR1 raises Stop as the run guard's handlers raise RunInterrupted (held in a section)."""
    def handler(signum, frame):
        if not shield.hold(Stop()):
            raise Stop()
    previous = signal.signal(signal.SIGUSR1, handler)
    yield
    signal.signal(signal.SIGUSR1, previous)


def test_a_signal_inside_a_section_is_raised_when_the_section_ends(holding_handler):
    done = []
    with pytest.raises(Stop):
        with shield.shielded():
            os.kill(os.getpid(), signal.SIGUSR1)
            for _ in range(1000):  # bytecodes after the signal: the handler has run by now
                pass
            done.append("rest of the section")
            assert shield.active()
    assert done == ["rest of the section"] and not shield.active()


def test_nested_sections_raise_at_the_outermost_end(holding_handler):
    order = []
    with pytest.raises(Stop):
        with shield.shielded():
            with shield.shielded():
                os.kill(os.getpid(), signal.SIGUSR1)
                sum(range(100))
            order.append("inner ended, still held")
    assert order == ["inner ended, still held"]


def test_outside_a_section_the_signal_raises_at_once(holding_handler):
    with pytest.raises(Stop):
        os.kill(os.getpid(), signal.SIGUSR1)
        sum(range(1000))
        pytest.fail("not interrupted")


def test_an_error_inside_the_section_goes_on_and_the_held_interrupt_is_dropped(holding_handler):
    with pytest.raises(ValueError, match="disk"):
        with shield.shielded():
            os.kill(os.getpid(), signal.SIGUSR1)
            sum(range(100))
            raise ValueError("disk full")
    assert not shield.active() and not shield._held


def test_other_threads_neither_open_sections_nor_hold():
    seen = {}

    def worker():
        with shield.shielded():
            seen["active"] = shield.active()
            seen["held"] = shield.hold(Stop())

    thread = threading.Thread(target=worker)
    thread.start()
    thread.join()
    assert seen == {"active": False, "held": False}


def test_a_signal_during_a_flush_leaves_the_chunk_in_every_sink(holding_handler, built_fmus, tmp_path):
    """A real run whose first sink is signalled while it writes the third chunk: the CSV and
    Parquet sinks behind it still get that chunk, and the run stops after it with the rows and the
    step count in agreement (the race a SIGTERM between the CSV and Parquet writes once lost)."""
    import pandas as pd

    from cosim.master.execution import Execution
    from cosim.observers import Recorder
    from cosim.observers.sinks import CsvSink, ParquetSink
    from cosim.scenario import parse_run_text
    from cosim.system import build_system

    class SignalledSink:
        def __init__(self):
            self.blocks = 0

        def write(self, block):
            self.blocks += 1
            if self.blocks == 3:
                os.kill(os.getpid(), signal.SIGUSR1)
                sum(range(1000))

        def close(self):
            pass

    text = (f"time: {{stop: 10.0, step: 0.01}}\nparticipants:\n"
            f"  plant: {{fmu: '{built_fmus['VehicleLongitudinal']}', parameters: {{u: 0.1}}}}\n"
            f"record: [plant.v]\n")
    system = build_system(parse_run_text(text, "shield.yaml"))
    algorithm = system.algorithm({"plant": ["v"]})
    columns = ["time", "plant.v"]
    first = SignalledSink()
    sinks = [first, CsvSink(tmp_path / "r.csv", columns), ParquetSink(tmp_path / "r.parquet", columns)]
    recorder = Recorder(algorithm, ["plant.v"], sinks, chunk_rows=10)
    execution = Execution(algorithm, 0.0, 10.0, [recorder])
    with pytest.raises(Stop):
        execution.run()
    csv, parquet = pd.read_csv(tmp_path / "r.csv"), pd.read_parquet(tmp_path / "r.parquet")
    # held until the step that filled the third chunk ended: 30 rows (t = 0 and 29 steps), no more
    assert first.blocks == 3 and execution.step_count == 29
    assert len(csv) == len(parquet) == recorder.rows == 30 and csv["plant.v"].tolist() == parquet["plant.v"].tolist()
