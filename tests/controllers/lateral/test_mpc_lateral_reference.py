"""Road geometry, lane-change transitions, obstacle detection and the clearance measure."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.lateral.reference import (
    LaneTransition,
    LateralReference,
    Obstacle,
    Road,
    rectangle_clearance,
)

MATHWORKS = Obstacle(X=50.0, Y=0.0, length=5.0, width=2.0, safe_half_length=5.0, safe_half_width=4.0, detection_distance=30.0)


def test_road_lanes_and_edges():
    road = Road(lane_width=4.0, lanes=3, start_lane=1)
    assert [road.centre(i) for i in range(3)] == [-4.0, 0.0, 4.0]
    assert (road.right_edge, road.left_edge) == (-6.0, 6.0)
    assert road.lane_of(3.1) == 2 and road.lane_of(-10.0) == 0
    two = Road(1.0, 2, 0)
    assert (two.right_edge, two.left_edge, two.centre(1)) == (-0.5, 1.5, 1.0)
    with pytest.raises(ValueError, match="lane 3 does not exist"):
        road.centre(3)
    with pytest.raises(ValueError, match="start_lane"):
        Road(4.0, 2, 2)


@pytest.mark.parametrize("shape", ["quintic", "cosine"])
def test_transition_values_and_derivatives(shape):
    T = LaneTransition(20.0, 50.0, 0.0, 4.0, shape)
    X = np.linspace(0.0, 90.0, 9001)
    Y, dY, ddY = T.evaluate(X)
    assert Y[X <= 20].max() == 0.0 and Y[X >= 70].min() == 4.0
    assert np.all(np.diff(Y) >= -1e-15)  # monotone
    assert T.evaluate(45.0)[0] == pytest.approx(2.0)  # symmetric about the midpoint
    inner = (X > 20.5) & (X < 69.5)
    np.testing.assert_allclose(np.gradient(Y, X)[inner], dY[inner], atol=1e-6)
    np.testing.assert_allclose(np.gradient(dY, X)[inner], ddY[inner], atol=1e-5)
    peak = {"quintic": 1.875, "cosine": math.pi / 2}[shape]
    assert dY.max() == pytest.approx(peak * 4.0 / 50.0, rel=1e-6)
    if shape == "quintic":  # slope and curvature vanish at both ends: steering starts at zero
        assert T.evaluate(20.0)[1:] == (0.0, 0.0) and abs(T.evaluate(70.0)[2]) < 1e-12


def reference(scenario, obstacle=MATHWORKS, lanes=3, start=1, **kw):
    road = Road(4.0, lanes, start)
    lane_change = LaneTransition(20.0, 50.0, road.centre(start), road.centre(start + 1)) if scenario == "lane_change" \
        else None
    return LateralReference(road, 2.0, scenario, lane_change, obstacle if scenario == "obstacle" else None,
                            min_clearance=0.5, **kw)


def test_preview_of_a_lane_change_and_the_road_bounds():
    ref = reference("lane_change", lanes=2, start=0)
    p = ref.preview(40.0, 10.0, 0.1, 20)  # X_i = 41 .. 60
    X = 40.0 + np.arange(1, 21)
    Y, dY, ddY = ref.lane_change.evaluate(X)
    np.testing.assert_allclose(p.Y_ref, Y)
    np.testing.assert_allclose(p.psi_ref, np.arctan(dY))
    np.testing.assert_allclose(p.psidot_ref, 10.0 * ddY / (1 + dY**2))
    assert p.now == (pytest.approx(ref.lane_change.evaluate(40.0)[0]), pytest.approx(math.atan(ref.lane_change.evaluate(40.0)[1])))
    # the car's body (half width 1 m) stays on the road [-2, 6]
    assert np.all(p.Y_lo == -1.0) and np.all(p.Y_hi == 5.0)
    before = ref.preview(0.0, 10.0, 0.1, 20)  # X_i up to 20: still the start lane
    assert np.all(before.Y_ref == 0.0) and np.all(before.psi_ref == 0.0)
    assert not before.Y_ref.flags.writeable  # cached constant arrays are read-only


def test_obstacle_is_detected_and_avoided_in_the_adjacent_lane():
    ref = reference("obstacle")
    early = ref.preview(10.0, 10.0, 0.1, 20)
    assert ref.detected_at is None and np.all(early.Y_ref == 0.0) and np.all(early.Y_lo == -5.0)
    ref.preview(20.0, 10.0, 0.1, 20)  # X_obs - detection = 20: detected
    assert ref.detected_at == 20.0
    assert (ref.avoid.X_start, ref.avoid.length, ref.avoid.Y_to) == (20.0, 25.0, 4.0)  # ends at X_obs - safe_half_length
    p = ref.preview(40.0, 10.0, 0.1, 20)  # X_i = 41 .. 60, safe zone X in [45, 55]
    X = 40.0 + np.arange(1, 21)
    inside = np.abs(X - 50.0) <= 5.0
    np.testing.assert_allclose(p.Y_lo[inside], 1.0 + 1.0 + 0.5)  # obstacle edge + half car + clearance
    np.testing.assert_allclose(p.Y_lo[~inside], -5.0)
    assert np.all(p.Y_hi == 5.0)
    after = ref.preview(70.0, 10.0, 0.1, 20)
    assert np.all(after.Y_ref == 4.0) and np.all(after.Y_lo == -5.0)  # stays in the passing lane
    ref.reset()
    assert ref.detected_at is None and ref.avoid is None


def test_obstacle_in_the_leftmost_lane_is_passed_on_the_right():
    # two lanes, centres -4 and 0, the car in the left one (start_lane 1) with the obstacle ahead
    ref = reference("obstacle", lanes=2, start=1)
    p = ref.preview(45.0, 10.0, 0.1, 10)  # X_i = 46 .. 55, all inside the safe zone
    assert ref.avoid.Y_to == -4.0
    np.testing.assert_allclose(p.Y_hi, -2.5)  # obstacle edge - half car - clearance
    assert np.all(p.Y_lo == -5.0)


def test_obstacle_outside_the_cars_lane_causes_no_manoeuvre():
    far = Obstacle(50.0, 8.0, 5.0, 2.0, 5.0, 4.0, 30.0)  # two lanes to the left
    ref = LateralReference(Road(4.0, 3, 0), 2.0, "obstacle", obstacle=far, min_clearance=0.5)
    p = ref.preview(40.0, 10.0, 0.1, 20)
    assert ref.detected_at == 40.0 and ref.avoid is None
    assert np.all(p.Y_ref == 0.0) and np.all(p.Y_lo == -1.0)


def brute_force_distance(X, Y, psi, L, W, o, n=400):
    """Smallest distance between points sampled on both rectangles' boundaries (disjoint case)."""

    def boundary(cx, cy, ang, length, width):
        t = np.linspace(-0.5, 0.5, n)
        pts = np.concatenate([np.c_[t * length, np.full(n, width / 2)], np.c_[t * length, np.full(n, -width / 2)],
                              np.c_[np.full(n, length / 2), t * width], np.c_[np.full(n, -length / 2), t * width]])
        c, s = math.cos(ang), math.sin(ang)
        return np.c_[cx + c * pts[:, 0] - s * pts[:, 1], cy + s * pts[:, 0] + c * pts[:, 1]]

    a, b = boundary(X, Y, psi, L, W), boundary(o.X, o.Y, 0.0, o.length, o.width)
    return np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)).min()


def test_clearance_known_cases():
    assert rectangle_clearance(50.0, 4.0, 0.0, 5.0, 2.0, MATHWORKS) == pytest.approx(2.0)  # lateral gap
    assert rectangle_clearance(40.0, 0.0, 0.0, 5.0, 2.0, MATHWORKS) == pytest.approx(5.0)  # gap in X
    assert rectangle_clearance(44.0, 3.0, 0.0, 5.0, 2.0, MATHWORKS) == pytest.approx(math.hypot(1.0, 1.0))
    assert rectangle_clearance(50.0, 1.5, 0.0, 5.0, 2.0, MATHWORKS) == pytest.approx(-0.5)  # penetration depth
    assert rectangle_clearance(50.0, 0.0, 0.0, 5.0, 2.0, MATHWORKS) == pytest.approx(-2.0)


@pytest.mark.parametrize("X, Y, psi", [(50.0, 3.2, 0.3), (44.0, 2.0, -0.4), (57.0, -2.6, 0.2), (41.0, 0.0, 1.2),
                                       (50.0, 2.3, 0.05)])
def test_clearance_of_a_rotated_car_equals_a_brute_force_distance(X, Y, psi):
    d = rectangle_clearance(X, Y, psi, 5.0, 2.0, MATHWORKS)
    assert d > 0
    assert d == pytest.approx(brute_force_distance(X, Y, psi, 5.0, 2.0, MATHWORKS), abs=2e-3)


def test_clearance_of_a_rotated_overlap_is_negative():
    assert rectangle_clearance(50.0, 2.1, 0.3, 5.0, 2.0, MATHWORKS) < 0  # a corner dips into the obstacle
    assert rectangle_clearance(50.0, 2.1, 0.0, 5.0, 2.0, MATHWORKS) > 0
