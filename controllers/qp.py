"""A receding-horizon QP solver on top of OSQP: set up once, update per step, hold on failure.

Problem (OSQP's form)::

    minimise    1/2 x^T P x + q^T x
    subject to  l <= A x <= u

:class:`QPSolver` is generic (any ``P, q, A, l, u``; the longitudinal and the lateral MPC both use
it). Its life cycle is

1. ``QPSolver(P, q, A, l, u, settings)``: OSQP ``setup`` once. The *sparsity patterns* of ``P``
   (its upper triangle, as OSQP requires) and ``A`` are fixed here and never change: pass a
   sparse matrix to choose the pattern (explicit zeros are kept as pattern entries), or a dense
   array to make the pattern the full (upper-triangular) matrix, so that any later values fit.
2. every step: ``update(q=, l=, u=, P=, A=)`` (all optional; ``P``/``A`` as dense arrays of the full
   shape, whose values are scattered into the fixed pattern, an error if a value falls outside
   it), then ``solve()``.
3. ``solve`` warm-starts OSQP from the previous plan shifted by one step (``shift``, default: drop
   the first entry, append a zero) and the previous dual solution, and returns a frozen
   :class:`QPResult` with status, iterations and OSQP's solve time.

Failure policy. A solve *succeeds* when OSQP reports ``solved`` (or ``solved inaccurate`` if
``accept_inaccurate``). Otherwise (infeasible, maximum iterations, time limit, non-convex,
contradictory bounds ``l > u``, ...) the result holds the last plan shifted by one step, with
``fallback=True`` and OSQP's status kept. :class:`~controllers.errors.InfeasibleQPError` is raised
when there is no plan to hold (no successful solve since construction or :meth:`QPSolver.reset`)
or when the failures in a row exceed ``max_consecutive_failures`` (default: the number of shift
blocks in ``x``, i.e. the held plan may be used for at most one horizon, after which it holds
only fill values).

OSQP 1.1.3 quirks handled here: polishing prints to stdout even with ``verbose=False`` (so it is
off by default); re-solving an unchanged problem after a successful solve can report a stale
``solved`` at ``max_iter`` (so ``q`` is re-sent when nothing was updated); ``l > u`` in an update
is not raised by the extension object (so the bounds are checked here).

Per-step speed. ``osqp.OSQP``'s Python methods add about 50 us per step on top of the solver (a
registry look-up for ``OSQP_INFTY`` in every ``update``, a namespace copy of the info struct in
every ``solve``). With ``direct_binding=True`` (default) the per-step calls go to the extension
object that ``osqp.OSQP`` itself forwards to (``OSQP._solver``: ``update_data_vec``,
``update_data_mat``, ``warm_start``, ``solve``, ``info``, ``solution``), with the same checks done
here; if that object is missing (a future osqp), the public methods are used.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from typing import Any, Literal

import numpy as np
import osqp
import scipy.sparse as sp

from controllers.base import ParameterError, check_ranges, make_config
from controllers.errors import InfeasibleQPError, ShapeError
from controllers.ranges import INT32_MAX, ranged

__all__ = ["QPResult", "QPSettings", "QPSolver", "ShiftPlan", "upper_triangle_pattern"]

_SOLVED = int(osqp.SolverStatus.OSQP_SOLVED)
_SOLVED_INACCURATE = int(osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
_PRIMAL_INFEASIBLE = int(osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE)
_OSQP_INFTY = float(osqp.constant("OSQP_INFTY"))
_STATUS_TEXT: dict[int, str] = {}  # status value -> OSQP's status text, filled as they occur
_RAW_METHODS = ("update_data_vec", "update_data_mat", "warm_start", "solve", "info", "solution")


_ITERATIONS = f"[1, {INT32_MAX}]"  # OSQP's iteration counts are C integers


@dataclass(frozen=True)
class QPSettings:
    """OSQP settings, always passed explicitly (``verbose`` is always off).

    Attributes
    ----------
    eps_abs, eps_rel : float
        Absolute and relative termination tolerances.
    eps_prim_inf, eps_dual_inf : float
        Infeasibility-detection tolerances.
    max_iter : int
        Maximum ADMM iterations.
    polish : bool
        Solution polishing (OSQP's ``polishing``). Off by default: besides its cost, OSQP 1.1.3
        prints "Polishing not needed ..." to stdout from C, even with ``verbose=False``.
    check_termination : int
        Check the termination criteria every this many iterations (OSQP's default 25 suits
        large problems; a small MPC QP converges in a handful).
    rho, alpha, sigma : float
        ADMM step size, relaxation and regularisation.
    adaptive_rho : bool
        Iteration-based rho adaptation (OSQP's mode 1; deterministic, unlike its time-based mode).
    adaptive_rho_interval : int
        Iterations between rho updates.
    scaling : int
        Ruiz scaling iterations.
    time_limit : float
        Time limit per solve [s]; 0 means none.
    warm_starting : bool
        Warm-start each solve (from the shifted previous plan, see :class:`QPSolver`).
    """

    eps_abs: float = ranged(1e-5, ">= 0")
    eps_rel: float = ranged(1e-5, ">= 0")
    eps_prim_inf: float = ranged(1e-5, "> 0")
    eps_dual_inf: float = ranged(1e-5, "> 0")
    max_iter: int = ranged(4000, _ITERATIONS)
    polish: bool = False
    check_termination: int = ranged(1, _ITERATIONS)
    rho: float = ranged(0.1, "> 0")
    alpha: float = ranged(1.6, "(0, 2)")
    sigma: float = ranged(1e-6, "> 0")
    adaptive_rho: bool = True
    adaptive_rho_interval: int = ranged(25, _ITERATIONS)
    scaling: int = ranged(10, "[0, 1000]")
    time_limit: float = ranged(0.0, ">= 0")
    warm_starting: bool = True

    def __post_init__(self):
        check_ranges(self)
        if self.eps_abs == 0 and self.eps_rel == 0:
            raise ParameterError("eps_abs and eps_rel cannot both be 0: OSQP would never stop (set one > 0, "
                                 "e.g. eps_abs = 1e-5)", ("eps_abs", "eps_rel"))

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> QPSettings:
        """Build from a mapping; unknown keys raise :class:`~controllers.base.ParameterError`."""
        return make_config(cls, values)

    def osqp_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for ``osqp.OSQP.setup`` (OSQP 1.x names)."""
        kwargs = {f.name: getattr(self, f.name) for f in fields(self)}
        kwargs["polishing"] = kwargs.pop("polish")
        kwargs["adaptive_rho"] = 1 if self.adaptive_rho else 0
        kwargs["time_limit"] = self.time_limit if self.time_limit > 0 else 1e10
        kwargs["verbose"] = False
        return kwargs


@dataclass(frozen=True)
class ShiftPlan:
    """Receding-horizon shift of a plan: drop the first ``block`` entries, fill the tail.

    ``fill="zero"`` appends zeros (for increment variables this holds the input);
    ``fill="repeat"`` repeats the last block (for absolute variables this holds the input).
    ``block=0`` leaves the plan unchanged.
    """

    block: int = ranged(1, ">= 0")
    fill: Literal["zero", "repeat"] = "zero"

    def __post_init__(self):
        check_ranges(self)
        if self.fill not in ("zero", "repeat"):
            raise ValueError(f"fill must be 'zero' or 'repeat', got {self.fill!r}")

    def __call__(self, x: np.ndarray) -> np.ndarray:
        b = self.block
        if b == 0:
            return x.copy()
        if x.size % b:
            raise ShapeError(f"plan length {x.size} is not a multiple of the shift block {b}")
        out = np.empty_like(x)
        out[:-b] = x[b:]
        if self.fill == "zero":
            out[-b:] = 0.0
        else:
            out[-b:] = x[-b:]
        return out


@dataclass(frozen=True, eq=False)
class QPResult:
    """Outcome of one :meth:`QPSolver.solve`.

    Attributes
    ----------
    x : ndarray, shape (n,)
        The plan to apply: OSQP's solution, or the held (shifted) plan when ``fallback``.
    y : ndarray, shape (m,) or None
        OSQP's dual solution (None when ``fallback``).
    status : str
        OSQP status text (e.g. ``"solved"``, ``"primal infeasible"``, ``"maximum iterations
        reached"``), or ``"primal infeasible (l > u)"`` when contradictory bounds were detected
        before calling OSQP.
    status_val : int
        OSQP status value (``osqp.SolverStatus``); 1 is solved.
    iterations : int
        ADMM iterations (0 when OSQP was not called).
    solve_time : float
        OSQP's reported solve time ``info.solve_time`` [s] (0 when OSQP was not called).
    obj_val : float
        ``1/2 x^T P x + q^T x`` at the solution (NaN when ``fallback``).
    fallback : bool
        True when ``x`` is the held plan rather than a solution of this QP.
    consecutive_failures : int
        Failed solves in a row, this one included (0 on success).
    """

    x: np.ndarray
    y: np.ndarray | None
    status: str
    status_val: int
    iterations: int
    solve_time: float
    obj_val: float
    fallback: bool
    consecutive_failures: int


def upper_triangle_pattern(n: int) -> sp.csc_matrix:
    """A CSC matrix whose pattern is the full upper triangle of an (n, n) matrix (values zero)."""
    indptr = np.concatenate([[0], np.cumsum(np.arange(1, n + 1))])
    indices = np.concatenate([np.arange(j + 1) for j in range(n)]) if n else np.zeros(0, int)
    return sp.csc_matrix((np.zeros(indptr[-1]), indices, indptr), shape=(n, n))


class _Pattern:
    """Fixed CSC pattern of a matrix and the gather indices that scatter dense values into it."""

    def __init__(self, name: str, matrix, shape: tuple[int, int], upper: bool):
        self.name, self.shape = name, shape
        if sp.issparse(matrix):
            csc = sp.csc_matrix(matrix, dtype=float, copy=True)
            if upper:
                coo = csc.tocoo()
                keep = coo.row <= coo.col
                csc = sp.csc_matrix((coo.data[keep], (coo.row[keep], coo.col[keep])), shape=shape)
            csc.sort_indices()
        else:
            dense = np.asarray(matrix, dtype=float)
            mask = np.triu(np.ones(shape, bool)) if upper else np.ones(shape, bool)
            cols, rows = np.nonzero(mask.T)  # column-major order, as CSC stores it
            indptr = np.concatenate([[0], np.cumsum(mask.sum(axis=0))])
            csc = sp.csc_matrix((dense[rows, cols], rows, indptr), shape=shape)
        self.csc = csc
        self.rows = csc.indices.copy()
        self.cols = np.repeat(np.arange(shape[1]), np.diff(csc.indptr))
        outside = np.triu(np.ones(shape, bool)) if upper else np.ones(shape, bool)
        outside[self.rows, self.cols] = False
        self.outside = outside if outside.any() else None

    def values(self, dense) -> np.ndarray:
        dense = np.asarray(dense.toarray() if sp.issparse(dense) else dense, dtype=float)
        if dense.shape != self.shape:
            raise ShapeError(f"{self.name} must have shape {self.shape}, got {dense.shape}")
        if self.outside is not None and np.any(dense[self.outside]):
            raise ValueError(f"{self.name} has nonzero entries outside its fixed sparsity pattern")
        values = dense[self.rows, self.cols]
        _check_finite(self.name, values)
        return values


def _check_finite(name: str, array: np.ndarray) -> None:
    # One reduction on the common path; the element-wise test only when the sum is not finite
    # (a sum of large finite values can overflow).
    if not math.isfinite(array.sum()) and not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite")


def _vector(name: str, value, size: int) -> np.ndarray:
    array = np.ascontiguousarray(value, dtype=float)
    if array.shape != (size,):
        raise ShapeError(f"{name} must have shape ({size},), got {array.shape}")
    return array


def _bounds_state(l: np.ndarray, u: np.ndarray) -> bool:
    """True when ``l <= u`` everywhere, False when some ``l_i > u_i``; ValueError on a NaN."""
    if (l <= u).all():
        return True
    if np.isnan(l).any() or np.isnan(u).any():
        raise ValueError("l and u must not contain NaN")
    return False


class QPSolver:
    """OSQP set up once; per step ``update`` then ``solve`` (see the module docstring).

    Parameters
    ----------
    P : array_like or sparse, shape (n, n)
        Cost Hessian; only its upper triangle is used. Its pattern is fixed here.
    q : array_like, shape (n,)
        Linear cost.
    A : array_like or sparse, shape (m, n)
        Constraint matrix; pattern fixed here.
    l, u : array_like, shape (m,)
        Bounds (``-inf``/``inf`` allowed).
    settings : QPSettings
        OSQP settings.
    shift : callable, optional
        ``shift(plan) -> plan`` of the same shape, used for the warm start and the fallback.
        Default :class:`ShiftPlan` ``(block=1, fill="zero")``.
    max_consecutive_failures : int, optional
        Fallbacks allowed in a row before :class:`InfeasibleQPError`; default ``n // block``.
    accept_inaccurate : bool
        Treat ``solved inaccurate`` as success.
    warm_start_shift : bool
        Warm-start from ``shift(plan)`` (True) or from ``plan`` itself (False). The fallback always
        shifts (time has moved on). Shifting is the classic receding-horizon guess; when the plan
        is not shift-consistent (e.g. ``nu < ny`` with a penalty on the input level), the
        unshifted plan can be the closer guess.
    direct_binding : bool
        Call OSQP's extension object directly per step (module docstring).
    """

    def __init__(
        self,
        P,
        q,
        A,
        l,
        u,
        settings: QPSettings = QPSettings(),
        *,
        shift: Callable[[np.ndarray], np.ndarray] | None = None,
        max_consecutive_failures: int | None = None,
        accept_inaccurate: bool = False,
        warm_start_shift: bool = True,
        direct_binding: bool = True,
    ):
        n = np.shape(P)[0] if not sp.issparse(P) else P.shape[0]
        m = np.shape(A)[0]
        if np.shape(P) != (n, n):
            raise ShapeError(f"P must be square, got shape {np.shape(P)}")
        if np.shape(A) != (m, n):
            raise ShapeError(f"A must have shape (m, {n}), got {np.shape(A)}")
        self.n, self.m = n, m
        self._P = _Pattern("P", P, (n, n), upper=True)
        self._A = _Pattern("A", A, (m, n), upper=False)
        self._P.values(P)  # checks finiteness and shape
        self._A.values(A)
        self.settings = settings
        self.shift = shift if shift is not None else ShiftPlan()
        # The default shift (drop one entry, append a zero) is done into a buffer on the warm start.
        self._shift_one_zero = type(self.shift) is ShiftPlan and self.shift.block == 1 and self.shift.fill == "zero"
        self._x0 = np.zeros(n)
        block = getattr(self.shift, "block", 1) or 1
        if max_consecutive_failures is None:
            max_consecutive_failures = max(n // block, 1)
        if max_consecutive_failures < 0:
            raise ValueError(f"max_consecutive_failures must be >= 0, got {max_consecutive_failures}")
        self.max_consecutive_failures = max_consecutive_failures
        self.accept_inaccurate = accept_inaccurate
        self.warm_start_shift = warm_start_shift
        self._q = _vector("q", q, n)
        _check_finite("q", self._q)
        self._l = np.maximum(_vector("l", l, m), -_OSQP_INFTY)
        self._u = np.minimum(_vector("u", u, m), _OSQP_INFTY)
        if not _bounds_state(self._l, self._u):
            raise ValueError("initial bounds must satisfy l <= u (contradictory bounds are only "
                             "accepted in update(), where they lead to the fallback)")
        self._osqp = osqp.OSQP()
        self._osqp.setup(self._P.csc, self._q, self._A.csc, self._l, self._u, **settings.osqp_kwargs())
        self._bounds_pushed = True
        self._dirty = True
        raw = getattr(self._osqp, "_solver", None)
        self.direct_binding = direct_binding and raw is not None and all(hasattr(raw, a) for a in _RAW_METHODS)
        self._raw = raw if self.direct_binding else None
        self.reset()

    # -- state ---------------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the plan and the failure count; the next solve starts cold (from zeros)."""
        self._plan: np.ndarray | None = None
        self._y: np.ndarray | None = None
        self._failures = 0

    @property
    def plan(self) -> np.ndarray | None:
        """The last returned plan (solution or held plan), or None."""
        return None if self._plan is None else self._plan.copy()

    _UPDATABLE = ("eps_abs", "eps_rel", "eps_prim_inf", "eps_dual_inf", "max_iter", "polish",
                  "check_termination", "alpha", "time_limit", "warm_starting")

    def set_settings(self, settings: QPSettings) -> None:
        """Change the settings OSQP allows to change after setup (tolerances, limits, polishing,
        termination checks, relaxation, warm starting); ValueError for any other change."""
        fixed = [f.name for f in fields(QPSettings)
                 if f.name not in self._UPDATABLE and getattr(settings, f.name) != getattr(self.settings, f.name)]
        if fixed:
            raise ValueError(f"settings {fixed} cannot change after setup; build a new QPSolver")
        kwargs = settings.osqp_kwargs()
        names = ["polishing" if k == "polish" else k for k in self._UPDATABLE]
        self._osqp.update_settings(**{k: kwargs[k] for k in names})
        self.settings = settings

    # -- per step ------------------------------------------------------------------------------
    def update(self, *, q=None, l=None, u=None, P=None, A=None) -> None:
        """Change ``q``, ``l``, ``u`` and the values of ``P`` and ``A`` (patterns stay fixed).

        ``P`` and ``A`` are dense arrays of the full shape (or sparse matrices); only the upper
        triangle of ``P`` is read. Raises ShapeError / ValueError on a wrong shape, a NaN, or a
        value outside the fixed pattern.
        """
        if q is not None:
            q = _vector("q", q, self.n)
            _check_finite("q", q)
            self._q = q
        if l is not None:
            self._l = np.maximum(_vector("l", l, self.m), -_OSQP_INFTY)
        if u is not None:
            self._u = np.minimum(_vector("u", u, self.m), _OSQP_INFTY)
        Px = None if P is None else self._P.values(P)
        Ax = None if A is None else self._A.values(A)
        push_bounds = False
        if l is not None or u is not None:
            push_bounds = self._bounds_pushed = _bounds_state(self._l, self._u)
        lv, uv = (self._l, self._u) if push_bounds else (None, None)
        self._dirty = True
        if self._raw is not None:
            if q is not None or push_bounds:
                self._raw.update_data_vec(q=q, l=lv, u=uv)
            if Px is not None or Ax is not None:
                self._raw.update_data_mat(P_x=Px, P_i=None, A_x=Ax, A_i=None)
        else:
            pairs = (("q", q), ("l", lv), ("u", uv), ("Px", Px), ("Ax", Ax))
            kwargs = {k: v for k, v in pairs if v is not None}
            if kwargs:
                self._osqp.update(**kwargs)

    def update_values(self, q: np.ndarray, l: np.ndarray, u: np.ndarray, Px: np.ndarray) -> None:
        """Trusted per-step update of ``q``, ``l``, ``u`` and the values of ``P``, without checks.

        For callers that guarantee by construction what :meth:`update` checks: float64 arrays of
        shapes (n,), (m,), (m,), all finite, ``l <= u``, ``|l|, |u| <= OSQP_INFTY``, and ``Px`` the
        values of ``P`` in the order of its fixed pattern (CSC, upper triangle, column by column:
        ``P[rows[k], cols[k]]`` with :attr:`P_rows`, :attr:`P_cols`). The solver keeps references
        to the arrays (they are what a later re-send uses), so a caller may only overwrite them
        right before its next ``update_values``. Anything else: use :meth:`update`.
        """
        self._q, self._l, self._u = q, l, u
        self._bounds_pushed = self._dirty = True
        if self._raw is not None:
            self._raw.update_data_vec(q, l, u)
            self._raw.update_data_mat(Px, None, None, None)
        else:
            self._osqp.update(q=q, l=l, u=u, Px=Px)

    @property
    def P_rows(self) -> np.ndarray:
        """Row indices of ``P``'s fixed pattern, in the order :meth:`update_values` takes ``Px``."""
        return self._P.rows

    @property
    def P_cols(self) -> np.ndarray:
        """Column indices of ``P``'s fixed pattern (see :attr:`P_rows`)."""
        return self._P.cols

    def solve(self, warm_start: bool = True) -> QPResult:
        """Solve the current QP; on failure hold the shifted plan or raise InfeasibleQPError.

        Parameters
        ----------
        warm_start : bool
            Start from the shifted previous plan and the previous duals (if any and if
            ``settings.warm_starting``); False starts from zeros.
        """
        return QPResult(*self.solve_fields(warm_start))

    def solve_fields(self, warm_start: bool = True) -> tuple:
        """As :meth:`solve`, but the fields of the :class:`QPResult` as a plain tuple, in the
        order of its attributes (no object built: the per-step fast path of a controller)."""
        if not self._bounds_pushed:
            return self._failure("primal infeasible (l > u)", _PRIMAL_INFEASIBLE, 0, 0.0)
        if not self._dirty:
            # OSQP 1.1.3 keeps a "solved" status when an unchanged problem is solved again and
            # stops at max_iter (it reports "solved" with large residuals); any data update resets
            # the status, so re-send q.
            self.update(q=self._q)
        self._dirty = False
        self._warm_start(warm_start)
        if self._raw is not None:
            self._raw.solve()
            info, solution = self._raw.info, self._raw.solution
            # The extension object returns a new array on every access of solution.x / .y.
            x, y = solution.x, solution.y
        else:
            res = self._osqp.solve(raise_error=False)
            info, x, y = res.info, np.array(res.x), np.array(res.y)
        status_val = int(info.status_val)
        status = _STATUS_TEXT.get(status_val)
        if status is None:  # OSQP's status text is a fixed function of its status value
            status = _STATUS_TEXT[status_val] = str(info.status)
        ok = status_val == _SOLVED or (self.accept_inaccurate and status_val == _SOLVED_INACCURATE)
        if not ok:
            return self._failure(status, status_val, int(info.iter), float(info.solve_time))
        x.setflags(False)  # write=False (read-only), positional: the cheapest call
        y.setflags(False)
        self._plan, self._y, self._failures = x, y, 0
        return (x, y, status, status_val, int(info.iter), float(info.solve_time), float(info.obj_val), False, 0)

    def _warm_start(self, warm: bool) -> None:
        if warm and self.settings.warm_starting and self._plan is not None:
            if not self.warm_start_shift:
                x0 = self._plan
            elif self._shift_one_zero:
                x0 = self._x0  # the default shift, into a buffer (its last entry stays 0)
                x0[:-1] = self._plan[1:]
            else:
                x0 = np.ascontiguousarray(self.shift(self._plan), dtype=float)
            y0 = self._y if self._y is not None else np.zeros(self.m)
        else:
            x0, y0 = np.zeros(self.n), np.zeros(self.m)
        if self._raw is not None:
            self._raw.warm_start(x0, y0)
        else:
            self._osqp.warm_start(x=x0, y=y0)

    def _failure(self, status: str, status_val: int, iterations: int, solve_time: float) -> tuple:
        self._failures += 1
        if self._plan is None:
            raise InfeasibleQPError(
                f"QP failed ({status}) and no feasible plan was found since the last reset",
                status, status_val, self._failures)
        if self._failures > self.max_consecutive_failures:
            raise InfeasibleQPError(
                f"QP failed ({status}) {self._failures} times in a row "
                f"(max_consecutive_failures={self.max_consecutive_failures})",
                status, status_val, self._failures)
        plan = np.ascontiguousarray(self.shift(self._plan), dtype=float)
        plan.flags.writeable = False
        self._plan = plan
        return (plan, None, status, status_val, iterations, solve_time, math.nan, True, self._failures)
