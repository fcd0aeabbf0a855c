"""Integer-tick time: no drift, exact conversion, rejection of sub-tick values."""

import pytest

from cosim.master.time import (
    TICKS_PER_SECOND,
    TimeResolutionError,
    step_ratio,
    to_seconds,
    to_ticks,
)


def test_decimal_seconds_convert_exactly():
    assert to_ticks(0.1) == 100_000_000
    assert to_ticks(0.001) == 1_000_000
    assert to_ticks(1e-3) == 1_000_000
    assert to_ticks(1800) == 1800 * TICKS_PER_SECOND


def test_a_million_steps_end_exactly_where_they_should():
    step = to_ticks(0.1)
    float_time = 0.0
    for _ in range(1_000_000):
        float_time += 0.1
    assert float_time != 100000.0  # accumulating floats drifts ...
    assert to_seconds(1_000_000 * step) == 100000.0  # ... integer ticks do not
    assert to_seconds(999_999 * step) == 99999.9


def test_sub_nanosecond_values_are_rejected():
    with pytest.raises(TimeResolutionError, match="nanoseconds"):
        to_ticks(1e-10)


@pytest.mark.parametrize("step,base,expected", [(0.2, 0.1, 2), (0.1, 0.1, 1), (0.15, 0.1, None),
                                                 (0.05, 0.1, None), (1.0, 0.001, 1000)])
def test_step_ratio_is_integer_or_none(step, base, expected):
    assert step_ratio(to_ticks(step), to_ticks(base)) == expected
