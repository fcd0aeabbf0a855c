"""Adaptive weights: Tables I and II, eq 12, row limits and table validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.base import ParameterError
from controllers.errors import PolicyTableError, RoadConditionError
from controllers.longitudinal.adaptive_weights import (
    AdaptiveWeights,
    Interval,
    PolicyRow,
    PolicyTable,
    PriorityScores,
    grade_table,
    slip_table,
)

WEIGHTS = AdaptiveWeights(grade_table(), slip_table())
DEG = math.radians


def below(x):
    return float(np.nextafter(x, -np.inf))


def above(x):
    return float(np.nextafter(x, np.inf))


def labels(theta, s):
    g, sl = WEIGHTS.grade, WEIGHTS.slip
    return g.rows[g.row_index(theta)].label, sl.rows[sl.row_index(s)].label


@pytest.mark.parametrize("theta, label", [
    (DEG(-90), "downgrade"), (below(DEG(-10)), "downgrade"), (DEG(-10), "flat"), (0.0, "flat"),
    (DEG(10), "flat"), (above(DEG(10)), "upgrade"), (DEG(90), "upgrade"),
])
def test_grade_rows_switch_exactly_at_the_limits(theta, label):
    # Table I: theta < -10, -10 <= theta <= 10, theta > 10 (both limits belong to "flat")
    assert labels(theta, 0.1)[0] == label


@pytest.mark.parametrize("s, label", [
    (-1.0, "braking"), (below(0.0), "braking"), (0.0, "newly constructed"), (below(0.2), "newly constructed"),
    (0.2, "dry asphalt"), (below(0.5), "dry asphalt"), (0.5, "snowy/wet"), (below(0.8), "snowy/wet"),
    (0.8, "icy"), (1.0, "icy"),
])
def test_slip_rows_switch_exactly_at_the_limits(s, label):
    # Table II: each row closed on the left, the last one also on the right
    assert labels(0.0, s)[1] == label


def test_weights_change_at_a_limit_and_not_inside_a_row():
    assert WEIGHTS.weights(0.0, below(0.2)) != WEIGHTS.weights(0.0, 0.2)
    assert WEIGHTS.weights(0.0, 0.2) == WEIGHTS.weights(0.0, below(0.5))
    assert WEIGHTS.weights(DEG(10), 0.3) != WEIGHTS.weights(above(DEG(10)), 0.3)


def test_row_weights_are_the_scores_divided_by_the_row_sum():
    w1, w2 = WEIGHTS.sub_weights(0.0, 0.9)  # flat: VR LS LS VR; icy: LS VR VR VR
    assert w1 == pytest.approx((3 / 8, 1 / 8, 1 / 8, 3 / 8))
    assert w2 == pytest.approx((1 / 10, 3 / 10, 3 / 10, 3 / 10))
    assert WEIGHTS.weights(0.0, 0.9) == pytest.approx(tuple(0.5 * a + 0.5 * b for a, b in zip(w1, w2)))


@pytest.mark.parametrize("theta", [DEG(-20), 0.0, DEG(15)])
@pytest.mark.parametrize("s", [-0.3, 0.1, 0.3, 0.6, 0.95])
@pytest.mark.parametrize("Ks", [0.0, 0.3, 1.0])
def test_weights_sum_to_one_and_follow_ks(theta, s, Ks):
    w = AdaptiveWeights(grade_table(), slip_table(), PriorityScores(1.0, 2.5, 4.0), Ks=Ks)
    W = w.weights(theta, s)
    assert sum(W) == pytest.approx(1.0, abs=1e-15) and all(v > 0 for v in W)
    g, sl = w.sub_weights(theta, s)
    assert W == pytest.approx(tuple(Ks * a + (1 - Ks) * b for a, b in zip(g, sl)))


def test_priorities_follow_the_paper_tables():
    grade = {r.label: " ".join(r.priorities) for r in grade_table().rows}
    slip = {r.label: " ".join(r.priorities) for r in slip_table().rows}
    assert grade == {"downgrade": "LS LS VR VR", "flat": "VR LS LS VR", "upgrade": "LS LS LS VR"}
    assert slip == {"braking": "LS IM LS VR", "newly constructed": "IM VR LS VR", "dry asphalt": "LS LS LS VR",
                    "snowy/wet": "LS LS LS IM", "icy": "LS VR VR VR"}


@pytest.mark.parametrize("rows, problem", [
    (("[-1, 0)", "[0.1, 0.5)", "[0.5, 1]"), "gap between rows [-1, 0) and [0.1, 0.5)"),
    (("[-1, 0)", "(0, 0.5)", "[0.5, 1]"), "gap between rows [-1, 0) and (0, 0.5)"),
    (("[-1, 0]", "[0, 0.5)", "[0.5, 1]"), "overlap between rows [-1, 0] and [0, 0.5)"),
    (("[-1, 0.3)", "[0.2, 0.5)", "[0.5, 1]"), "overlap between rows [-1, 0.3) and [0.2, 0.5)"),
    (("[-1, 1]", "[0.2, 0.5)", "[0.5, 1]"), "overlap"),
    (("[-1, 0)", "[0, 0.5)", "[0.5, 0.9]"), "not at the domain end"),
    (("(-1, 0)", "[0, 0.5)", "[0.5, 1]"), "does not start at the domain start"),
])
def test_tables_with_gaps_or_overlaps_are_rejected_by_name(rows, problem):
    with pytest.raises(PolicyTableError, match="Table II \\(slip\\)") as info:
        slip_table(rows, ("LS LS LS VR",) * 3, ())
    assert problem in str(info.value)


def test_grade_table_gap_is_reported_in_degrees_converted_rows():
    with pytest.raises(PolicyTableError, match="Table I \\(grade\\).*gap"):
        grade_table(("[-90, -10)", "(-10, 10]", "(10, 90]"))


def test_malformed_rows_and_values_outside_the_domain():
    with pytest.raises(PolicyTableError, match="cannot read interval"):
        Interval.parse("0 to 1")
    with pytest.raises(PolicyTableError, match="empty"):
        Interval(1.0, 1.0)
    with pytest.raises(PolicyTableError, match="4 priorities"):
        PolicyRow(Interval(0.0, 1.0), ("LS", "XX", "VR", "VR"))
    with pytest.raises(PolicyTableError, match="3 row intervals but 2 priority rows"):
        slip_table(("[-1, 0)", "[0, 0.5)", "[0.5, 1]"), ("LS LS LS VR",) * 2, ())
    with pytest.raises(RoadConditionError, match="outside"):
        WEIGHTS.weights(0.0, 1.2)
    with pytest.raises(RoadConditionError, match="Table I"):
        WEIGHTS.weights(DEG(95), 0.1)
    with pytest.raises(PolicyTableError, match="no rows"):
        PolicyTable("T", Interval(0.0, 1.0, True, True), ())


def test_scores_and_ks_are_validated():
    with pytest.raises(ParameterError, match="LS <= IM <= VR"):
        PriorityScores(LS=3.0, IM=2.0, VR=1.0)
    with pytest.raises(ParameterError, match="Ks"):
        AdaptiveWeights(grade_table(), slip_table(), Ks=1.5)
