"""Road, lane-change reference, static obstacle and clearance for the lateral MPC (paper 2).

Frame: a straight road along ``X``; ``Y`` is the lateral position, positive to the left. Lanes are
numbered ``0 .. lanes-1`` from right to left, the centre of the car's start lane is ``Y = 0``, so
lane ``i`` has its centre at ``(i - start_lane) W`` (``W`` the lane width) and the road spans
``[-(start_lane + 1/2) W, (lanes - start_lane - 1/2) W]``.

Reference. ``Y_ref(X)`` moves from one lane centre to another over ``[X_start, X_start + L]``
with a smooth transition ``Y = Y_a + (Y_b - Y_a) s(xi)``, ``xi = clip((X - X_start) / L, 0, 1)``:
``quintic`` ``s = 10 xi^3 - 15 xi^4 + 6 xi^5`` (zero slope and curvature at both ends: the
steering starts and ends at zero) or ``cosine`` ``s = (1 - cos(pi xi)) / 2``. The heading
reference is the path's ``psi_ref = atan(dY_ref/dX)`` and the yaw-rate reference
``psidot_ref = vx (d^2Y_ref/dX^2) / (1 + (dY_ref/dX)^2)``.

Obstacle (after MathWorks' obstacle-avoidance example). A static rectangle ``length x width``
centred at ``(X_obs, Y_obs)``, with a safe zone ``|X - X_obs| <= safe_half_length``, ``|Y - Y_obs| <=
safe_half_width``. It is *detected* once the car's ``X >= X_obs - detection_distance``. If the reference
lane then lies inside the safe zone's ``Y`` range, the reference changes lane (to the left if there
is a lane there, else to the right) with a transition that starts at the detection point and ends
where the safe zone starts (``X_obs - safe_half_length``), and stays in that lane. From detection on, every
predicted position ``X_i`` with ``|X_i - X_obs| <= safe_half_length`` gets the lateral constraint (softened
by the MPC)::

    Y_i >= Y_obs + width/2 + car_width/2 + min_clearance      (passing on the left)
    Y_i <= Y_obs - width/2 - car_width/2 - min_clearance      (passing on the right)

Road boundaries (softened by the MPC): the car's body stays on the road with a margin,
``right_edge + car_width/2 + margin <= Y_i <= left_edge - car_width/2 - margin``.

Clearance (:func:`rectangle_clearance`): the signed distance between the car's body rectangle
(``car_length x car_width``, centred on the centre of gravity ``(X, Y)``, rotated by ``psi``) and
the obstacle's rectangle: the Euclidean distance between the two sets when they are disjoint, and
minus the penetration depth (the smallest overlap over the separating-axis directions) when they
overlap. When the ``X`` ranges overlap and ``psi = 0`` it is the lateral gap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import numpy as np

from controllers.base import ParameterError, check_ranges
from controllers.ranges import REQUIRED, ranged

__all__ = [
    "NO_OBSTACLE_CLEARANCE",
    "LaneTransition",
    "LateralReference",
    "Obstacle",
    "Preview",
    "Road",
    "rectangle_clearance",
]

MAX_LANES = 100  # lanes of a road: more is no road (and the native FMU's lane numbers are C ints)

#: Clearance reported when there is no obstacle [m] (a number, never NaN).
NO_OBSTACLE_CLEARANCE = 1.0e6


@dataclass(frozen=True)
class Road:
    """Straight road of ``lanes`` lanes of width ``lane_width`` [m]; ``Y = 0`` at the start lane's centre."""

    lane_width: float = ranged(REQUIRED, "> 0")
    lanes: int = ranged(REQUIRED, f"[1, {MAX_LANES}]")
    start_lane: int = ranged(REQUIRED, f"[0, {MAX_LANES - 1}]")

    def __post_init__(self):
        check_ranges(self)
        if not self.start_lane < self.lanes:
            raise ParameterError(f"need 0 <= start_lane < lanes, got lanes = {self.lanes}, start_lane = "
                                 f"{self.start_lane}", ("start_lane", "lanes"))

    def centre(self, lane: int) -> float:
        """``Y`` of the centre of lane ``lane`` (0 = rightmost) [m]."""
        if not 0 <= lane < self.lanes:
            raise ValueError(f"lane {lane} does not exist (lanes 0..{self.lanes - 1})")
        return (lane - self.start_lane) * self.lane_width

    @property
    def right_edge(self) -> float:
        return -(self.start_lane + 0.5) * self.lane_width

    @property
    def left_edge(self) -> float:
        return (self.lanes - self.start_lane - 0.5) * self.lane_width

    def lane_of(self, Y: float) -> int:
        """The lane whose centre is nearest to ``Y`` (clipped to the road)."""
        return min(max(round(Y / self.lane_width) + self.start_lane, 0), self.lanes - 1)


@dataclass(frozen=True)
class LaneTransition:
    """Smooth move of ``Y_ref`` from ``Y_from`` to ``Y_to`` over ``[X_start, X_start + length]``."""

    X_start: float = ranged(REQUIRED)
    length: float = ranged(REQUIRED, "> 0")
    Y_from: float = ranged(REQUIRED)
    Y_to: float = ranged(REQUIRED)
    shape: Literal["quintic", "cosine"] = "quintic"

    def __post_init__(self):
        check_ranges(self)
        if self.shape not in ("quintic", "cosine"):
            raise ValueError(f"shape must be 'quintic' or 'cosine', got {self.shape!r}")

    @cached_property
    def _quintic(self) -> np.ndarray:
        # columns: Y, dY/dX, d2Y/dX2 as polynomials in xi (rows: xi^0 .. xi^5)
        L, dY = self.length, self.Y_to - self.Y_from
        C = np.zeros((6, 3))
        C[0, 0] = self.Y_from
        C[3:, 0] = dY * np.array([10.0, -15.0, 6.0])
        C[2:5, 1] = dY / L * np.array([30.0, -60.0, 30.0])
        C[1:4, 2] = dY / L**2 * np.array([60.0, -180.0, 120.0])
        return C

    def evaluate(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(Y, dY/dX, d^2Y/dX^2)`` at the positions ``X``."""
        X = np.asarray(X, dtype=float)
        L, dY = self.length, self.Y_to - self.Y_from
        xi = np.minimum(np.maximum((X - self.X_start) * (1.0 / L), 0.0), 1.0)
        if self.shape == "quintic":
            R = (xi[..., None] ** _POWERS) @ self._quintic
            return R[..., 0], R[..., 1], R[..., 2]
        inside = (X > self.X_start) & (X < self.X_start + L)
        s = 0.5 * (1.0 - np.cos(math.pi * xi))
        ds = (0.5 * math.pi * dY / L) * np.sin(math.pi * xi)
        dds = np.where(inside, (0.5 * math.pi**2 * dY / L**2) * np.cos(math.pi * xi), 0.0)
        return self.Y_from + dY * s, ds, dds


_POWERS = np.arange(6.0)


@dataclass(frozen=True)
class Obstacle:
    """Static rectangular obstacle and its safe zone (all in metres)."""

    X: float = ranged(REQUIRED)
    Y: float = ranged(REQUIRED)
    length: float = ranged(REQUIRED, "> 0")
    width: float = ranged(REQUIRED, "> 0")
    safe_half_length: float = ranged(REQUIRED, "> 0")
    safe_half_width: float = ranged(REQUIRED, "> 0")
    detection_distance: float = ranged(REQUIRED, ">= 0")

    def __post_init__(self):
        check_ranges(self)


@dataclass(frozen=True, eq=False)
class Preview:
    """References and soft bounds of ``Y`` at the predicted positions ``X[1..N]``.

    ``Y_ref``, ``psi_ref``, ``psidot_ref`` [m, rad, rad/s] and ``Y_lo``, ``Y_hi`` [m] have length N;
    ``now`` holds ``(Y_ref, psi_ref)`` at the current position.
    """

    Y_ref: np.ndarray
    psi_ref: np.ndarray
    psidot_ref: np.ndarray
    Y_lo: np.ndarray
    Y_hi: np.ndarray
    now: tuple[float, float]


class LateralReference:
    """The reference and soft bounds over the horizon; latches the obstacle detection.

    Parameters
    ----------
    road : Road
    car_width : float
        Body width [m] (boundary and obstacle constraints act on the centre with this half width).
    scenario : "lane_keep", "lane_change" or "obstacle"
    lane_change : LaneTransition or None
        The lane change of ``scenario="lane_change"``.
    obstacle : Obstacle or None
        The obstacle of ``scenario="obstacle"``.
    shape : "quintic" or "cosine"
        Transition shape of the avoidance manoeuvre.
    min_clearance : float
        Lateral clearance to the obstacle demanded by the constraint [m].
    boundary_margin : float
        Margin between the body and the road edge demanded by the boundary constraint [m].
    """

    def __init__(self, road: Road, car_width: float, scenario: Literal["lane_keep", "lane_change", "obstacle"],
                 lane_change: LaneTransition | None = None, obstacle: Obstacle | None = None,
                 shape: Literal["quintic", "cosine"] = "quintic", min_clearance: float = 0.0,
                 boundary_margin: float = 0.0):
        if scenario == "lane_change" and lane_change is None:
            raise ValueError("scenario 'lane_change' needs a lane_change transition")
        if scenario == "obstacle" and obstacle is None:
            raise ValueError("scenario 'obstacle' needs an obstacle")
        self.road, self.car_width, self.scenario = road, car_width, scenario
        self.lane_change, self.obstacle, self.shape = lane_change, obstacle, shape
        self.min_clearance, self.boundary_margin = min_clearance, boundary_margin
        half = 0.5 * car_width + boundary_margin
        self.Y_min, self.Y_max = road.right_edge + half, road.left_edge - half
        if self.Y_min > self.Y_max:
            raise ValueError("the car (with the boundary margin) is wider than the road")
        self.reset()

    def reset(self) -> None:
        """Forget the obstacle detection: the reference is the scenario's initial one."""
        self.detected_at: float | None = None
        self.avoid: LaneTransition | None = None
        self._side = 0  # +1 passing on the left, -1 on the right, 0 no constraint
        self._constants: dict[tuple[int, float], np.ndarray] = {}

    def _transition(self) -> LaneTransition | None:
        return self.lane_change if self.scenario == "lane_change" else self.avoid

    def _constant(self, N: int, value: float) -> np.ndarray:
        key = (N, value)
        array = self._constants.get(key)
        if array is None:
            array = np.full(N, value)
            array.flags.writeable = False
            self._constants[key] = array
        return array

    def _detect(self, X_now: float) -> None:
        o = self.obstacle
        if self.detected_at is not None or X_now < o.X - o.detection_distance:
            return
        self.detected_at = X_now
        Y_lane = self.road.centre(self.road.start_lane)
        if abs(Y_lane - o.Y) > o.safe_half_width:
            return  # the obstacle is not in the car's lane: no manoeuvre, no constraint
        lane = self.road.start_lane
        target = lane + 1 if lane + 1 < self.road.lanes else lane - 1
        if target < 0:
            raise ValueError("the obstacle blocks a one-lane road: there is no lane to pass in")
        Y_to = self.road.centre(target)
        self._side = 1 if Y_to > o.Y else -1
        X_end = o.X - o.safe_half_length
        length = max(X_end - X_now, 1e-3 * self.road.lane_width)
        self.avoid = LaneTransition(X_now, length, Y_lane, Y_to, self.shape)

    def preview(self, X_now: float, vx: float, Ts: float, N: int) -> Preview:
        """References and bounds at ``X_i = X_now + vx i Ts``, ``i = 1..N`` (arrays read-only)."""
        if self.scenario == "obstacle":
            self._detect(X_now)
        X_end = X_now + vx * Ts * N
        T = self._transition()
        if T is None or X_end <= T.X_start or X_now >= T.X_start + T.length:
            # the whole horizon is on a straight lane: constant reference (cached arrays)
            Y0 = 0.0 if T is None else (T.Y_from if X_end <= T.X_start else T.Y_to)
            Y_ref, zeros = self._constant(N, Y0), self._constant(N, 0.0)
            psi_ref, psidot_ref, now = zeros, zeros, (Y0, 0.0)
        else:
            X = X_now + vx * Ts * np.arange(N + 1)
            Y, dY, ddY = T.evaluate(X)
            psi = np.arctan(dY)
            Y_ref, psi_ref, psidot_ref = Y[1:], psi[1:], vx * ddY[1:] / (1.0 + dY[1:] ** 2)
            now = (float(Y[0]), float(psi[0]))
        lo, hi = self._constant(N, self.Y_min), self._constant(N, self.Y_max)
        o = self.obstacle
        if self._side != 0 and X_end >= o.X - o.safe_half_length and X_now + vx * Ts <= o.X + o.safe_half_length:
            near = np.abs(X_now + vx * Ts * np.arange(1, N + 1) - o.X) <= o.safe_half_length
            offset = 0.5 * o.width + 0.5 * self.car_width + self.min_clearance
            if self._side > 0:
                lo = np.where(near, max(self.Y_min, o.Y + offset), self.Y_min)
            else:
                hi = np.where(near, min(self.Y_max, o.Y - offset), self.Y_max)
        return Preview(Y_ref, psi_ref, psidot_ref, lo, hi, now)


def _point_to_box(dx: float, dy: float, c: float, s: float, hl: float, hw: float) -> float:
    """Distance from a point at offset (dx, dy) from a rectangle's centre (axis (c, s), half sizes
    hl, hw) to the rectangle; 0 inside."""
    a = abs(dx * c + dy * s) - hl
    b = abs(dy * c - dx * s) - hw
    if a <= 0.0:
        return max(b, 0.0)
    if b <= 0.0:
        return a
    return math.sqrt(a * a + b * b)


def rectangle_clearance(X: float, Y: float, psi: float, car_length: float, car_width: float,
                        obstacle: Obstacle) -> float:
    """Signed distance [m] between the car's rotated body and the obstacle (module docstring).

    Overlap: the separating-axis test of two oriented boxes along the four edge normals (closed
    form), the depth being the smallest overlap. Disjoint convex polygons are closest at a vertex
    of one of them, so the distance is the smallest vertex-to-rectangle distance.
    """
    c, s = math.cos(psi), math.sin(psi)
    ac, as_ = abs(c), abs(s)
    hl, hw = 0.5 * car_length, 0.5 * car_width
    ol, ow = 0.5 * obstacle.length, 0.5 * obstacle.width
    dx, dy = obstacle.X - X, obstacle.Y - Y  # obstacle centre relative to the car's
    overlaps = (ac * hl + as_ * hw + ol - abs(dx),
                as_ * hl + ac * hw + ow - abs(dy),
                hl + ac * ol + as_ * ow - abs(dx * c + dy * s),
                hw + as_ * ol + ac * ow - abs(dy * c - dx * s))
    if min(overlaps) > 0.0:
        return -min(overlaps)
    lx, ly, wx, wy = c * hl, s * hl, -s * hw, c * hw  # the car's half-length and half-width vectors
    d = math.inf
    for sx, sy in ((1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)):
        # a car corner against the obstacle, an obstacle corner against the car
        d = min(d, _point_to_box(sx * lx + sy * wx - dx, sx * ly + sy * wy - dy, 1.0, 0.0, ol, ow),
                _point_to_box(dx + sx * ol, dy + sy * ow, c, s, hl, hw))
    return d
