"""The motion planner (paper, Theorem 4.2 and Section 5).

    p(t) = p0(t) psi(t) + pT(T - t) psi(T - t),     f(t) = sum_{l<=N} c_l p^(2l)(t),

with psi the Gevrey step of order s and c_l the series coefficients of the
symbolic layer. Everything the plan reports is a series in the even
derivatives of p: the tip w(0, t), its slope, and the profile w(x, t).

Time is scaled internally to tau = t / T in [0, 1], so the coefficients used are
c_l T^(-2l): this keeps c_l p^(2l) within float64 range for any T.
Outside [0, T] every output holds its value at the nearer end, so all stay continuous;
for rest states (the usual case) that is the beam at rest with zero velocities.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import mpmath
import numpy as np

from flatbeam.common.checks import MAX_TERMS, RANGES, in_range, physical, positive, range_rule, terms
from flatbeam.common.errors import InputError
from flatbeam.symbolic.beam import Beam, reject_unknown_keys
from flatbeam.symbolic.generating import GeneratingFunctions, SeriesCoefficients, generating_functions

from .flat_output import Constant, ExponentialPolynomial, FlatOutputSource, PlanError, as_source
from .gevrey import GevreyStep, gevrey_step

DEFAULT_TOL = 1e-12
AUTO_N_MAX = 30
TRANSFER_KEYS = ("T", "s", "N", "start", "end", "tol")


@dataclass(frozen=True)
class Transfer:
    """What to plan: duration T, Gevrey order s, truncation N (or "auto"), start and end flat outputs.

    The defaults are the paper's Problem 2 (T = 3, s = 1.5, N = 20, rest at 0.4 m -> rest at 0):
    one rule for every missing value, in Python, in a config file and on the command line. Immutable
    (``dataclasses.replace(transfer, T=2)`` makes a checked copy): a field changed after the checks
    would be planned with neither the check nor the flat outputs derived from it.

    Parameters
    ----------
    T : float
        Duration of the move in s (> 0).
    s : float
        Gevrey order of the step, 1 < s < 2: nearer 1 is a sharper step with faster growing
        derivatives (more terms, larger cart excursions), nearer 2 a smoother one.
    N : int or "auto"
        Number of series terms beyond the first (0..200), or ``"auto"``: the smallest N whose omitted
        terms are below ``tol`` for every delivered signal (:func:`flatbeam.make_plan`).
    start, end : float, str or flat-output source
        The flat output before and after the move: a number is rest at that cart position (m); a
        string is an exponential polynomial in ``t`` such as ``"1 + 10*t**2*exp(-2*t)"`` (a start in
        motion, the paper's Problem 1).
    tol : float
        Relative tolerance of ``N = "auto"``, in (0, 1).

    Raises
    ------
    flatbeam.InputError
        A value out of its range (a ``PlanError``, naming the field).
    """

    T: float = 3.0
    s: float = 1.5
    N: int | str = 20
    start: Any = 0.4
    end: Any = 0.0
    tol: float = DEFAULT_TOL
    p0: FlatOutputSource = field(init=False, repr=False)
    pT: FlatOutputSource = field(init=False, repr=False)

    def __post_init__(self):
        checked = object.__setattr__  # the checked values replace the given ones once, here
        checked(self, "T", positive("transfer.T", self.T, PlanError))
        checked(self, "s", in_range("transfer.s", self.s, 1, 2, PlanError, open_low=True, open_high=True))
        checked(self, "tol", in_range("transfer.tol", self.tol, 0, 1, PlanError, open_low=True, open_high=True))
        if self.N != "auto":
            try:
                checked(self, "N", terms("transfer.N", self.N))
            except InputError:
                raise PlanError(f"transfer.N = {self.N!r}: must be \"auto\" or a whole number in "
                                f"[0, {MAX_TERMS}]") from None
        checked(self, "p0", as_source(self.start, "transfer.start"))
        checked(self, "pT", as_source(self.end, "transfer.end"))

    @classmethod
    def from_mapping(cls, table: dict) -> "Transfer":
        """A user's transfer (a config table): also within the physical RANGES of common.checks, which
        the planner's own probes (T of microseconds in a parameter box) need not meet."""
        reject_unknown_keys(table, TRANSFER_KEYS, "transfer", PlanError)
        transfer = cls(**table)
        physical("transfer.T", transfer.T, PlanError, shown=table.get("T"))
        _bounded(transfer.p0, transfer.start, "transfer.start", transfer.T)
        _bounded(transfer.pT, transfer.end, "transfer.end", transfer.T)
        return transfer

    @property
    def rest_to_rest(self) -> bool:
        return isinstance(self.p0, Constant) and isinstance(self.pT, Constant)


def _bounded(source: FlatOutputSource, raw: Any, field: str, T: float) -> FlatOutputSource:
    """A start or end position within RANGES on [0, T] (checked before any work: a flat output of
    1e180 m overflows the plan's derivatives)."""
    if not isinstance(source, (Constant, ExponentialPolynomial)):
        return source  # a caller's own source object: its values are its own business
    low, high, _ = RANGES[field]
    with np.errstate(all="ignore"):
        q = source.derivatives(np.linspace(0.0, T, 201), 0)[0]
    if not np.all((q >= low) & (q <= high)):
        worst = q[np.argmax(~((q >= low) & (q <= high)))]
        raise PlanError(f"{field} = {raw!r}: its values on [0, T] {range_rule(field)} (value {worst:.3g})")
    return source


PROBLEMS = {
    1: dict(T=3.0, s=1.5, N=20, start="1 + 10*t**2*exp(-2*t)", end=0.0),
    2: dict(T=3.0, s=1.5, N=20, start=0.4, end=0.0),  # = Transfer()'s defaults (test_defaults_rule)
}


def problem(number: int) -> tuple[Beam, Transfer]:
    """The paper's Problem 1 or 2 (Section 5): the experiment's beam, T = 3, s = 1.5, N = 20.

    Problem 1 starts in motion (the flat output ``1 + 10 t² exp(-2t)``) and ends at rest at 0;
    Problem 2 is the rest-to-rest move 0.4 m -> 0 (the defaults of :class:`flatbeam.Transfer`).

    Parameters
    ----------
    number : int
        1 or 2.

    Returns
    -------
    beam : flatbeam.Beam
        The experiment's beam (``Beam.experiment()``).
    transfer : flatbeam.Transfer
        The problem's transfer.
    """
    if number not in PROBLEMS:
        raise PlanError(f"problem = {number!r}: must be 1 or 2")
    return Beam.experiment(), Transfer(**PROBLEMS[number])


@dataclass
class Signals:
    """Plan outputs on a time grid."""

    t: np.ndarray
    f: np.ndarray  # cart position
    f_dot: np.ndarray
    f_ddot: np.ndarray
    tip: np.ndarray  # w(0, t)
    tip_slope: np.ndarray  # w_x(0, t)


class MotionPlan:
    """A planned transfer: f and its derivatives, the tip, and the beam state at any (x, t).

    Made by :func:`flatbeam.make_plan`, which checks the truncation; construct it directly only with
    coefficients and a truncation checked the same way. ``signals(t)`` gives f, f', f'', the tip and
    the tip slope on a time grid; ``profile(x, t)`` the deflection w(x, t) and its derivatives;
    ``start_state(x)`` and ``end_state(x)`` the beam's state at t = 0 and t = T.

    Parameters
    ----------
    beam : flatbeam.Beam
        The beam the plan is made for.
    transfer : flatbeam.Transfer
        The move.
    coefficients : flatbeam.symbolic.generating.SeriesCoefficients
        The series coefficients of f, the tip and the tip slope (:func:`flatbeam.series_coefficients`).
    N : int
        The number of series terms used beyond the first.
    truncation : float
        The omitted terms' estimated size relative to the largest value, worst delivered signal.
    term_sizes : numpy.ndarray
        max_t ``|c_l p^(2l)(t)|`` for l = 0, 1, ...: how fast the series of f converges.
    """

    def __init__(self, beam: Beam, transfer: Transfer, coefficients: SeriesCoefficients, N: int,
                 truncation: float, term_sizes: np.ndarray):
        self.beam = beam
        self.transfer = transfer
        self.coefficients = coefficients
        self.N = N
        self.truncation = truncation  # omitted terms relative to the largest value, worst delivered signal
        self.term_sizes = term_sizes  # max_t |c_l p^(2l)| for l = 0..len-1
        self._c = {name: np.array([float(v) for v in _scaled(getattr(coefficients, name), transfer.T, N)])
                   for name in ("input", "tip", "tip_slope")}

    @property
    def T(self) -> float:
        return self.transfer.T

    # -- flat output ---------------------------------------------------------------------
    def flat_output(self, t, order: int) -> np.ndarray:
        """d^n p / d tau^n (tau = t/T) for n = 0..order at times t clamped to [0, T]."""
        T = self.T
        tau = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, T) / T
        psi = gevrey_step(tau, 1.0, self.transfer.s, order)
        # d^k/dtau^k of psi(1 - tau) = -psi^(k)(tau) for k >= 1 (psi(1 - tau) = 1 - psi(tau))
        psi_rev = -psi.copy()
        psi_rev[0] = 1.0 - psi[0]
        out = _leibniz(self.transfer.p0, tau * T, T, psi, order, sign=1)
        out += _leibniz(self.transfer.pT, (1.0 - tau) * T, T, psi_rev, order, sign=-1)
        return out

    def signals(self, t) -> Signals:
        """The plan's outputs at the times ``t`` (s; clamped to [0, T], so the ends hold outside).

        Parameters
        ----------
        t : float or array_like
            Times in s.

        Returns
        -------
        flatbeam.fmu_planner.planner.Signals
            ``t``, the cart position ``f`` (m), ``f_dot``, ``f_ddot``, the tip ``tip`` = w(0, t) (m)
            and ``tip_slope`` = w_x(0, t), as arrays.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        P = self.flat_output(t, 2 * self.N + 2)
        T = self.T
        even = lambda c, k: (c[:, None] * P[k::2][: self.N + 1]).sum(axis=0) / T**k  # noqa: E731
        c, tip, slope = self._c["input"], self._c["tip"], self._c["tip_slope"]
        return Signals(t=t, f=even(c, 0), f_dot=even(c, 1), f_ddot=even(c, 2),
                       tip=even(tip, 0), tip_slope=even(slope, 0))

    def f(self, t) -> np.ndarray:
        return self.signals(t).f

    # -- the beam state --------------------------------------------------------------------
    def profile(self, x, t, x_derivative: int = 0, t_derivative: int = 0) -> np.ndarray:
        """d^i/dx^i d^j/dt^j w(x, t): shape (len(t), len(x)) (float64 profile coefficients)."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        a = self.coefficients.profile(x, x_derivative)[: self.N + 1]  # (N+1, nx)
        a = a * (self.T ** (-2.0 * np.arange(self.N + 1)))[:, None]
        P = self.flat_output(t, 2 * self.N + t_derivative)[t_derivative::2][: self.N + 1]  # (N+1, nt)
        return (P.T @ a) / self.T**t_derivative

    def state(self, x, t: float) -> dict[str, np.ndarray | float]:
        """z(t) = [w(., t), w_t(., t), w_t(0, t), w_xt(0, t)] on the grid x."""
        w = self.profile(x, [t])[0]
        w_t = self.profile(x, [t], t_derivative=1)[0]
        tip_v = self.profile([0.0], [t], t_derivative=1)[0, 0]
        tip_slope_v = self.profile([0.0], [t], x_derivative=1, t_derivative=1)[0, 0]
        return {"w": w, "w_t": w_t, "tip_velocity": tip_v, "tip_slope_velocity": tip_slope_v}

    def start_state(self, x):
        """The planned state at t = 0 on the grid x (see :meth:`state`): a plant started there follows the plan."""
        return self.state(x, 0.0)

    def end_state(self, x):
        """The planned state at t = T on the grid x (see :meth:`state`): at rest for a rest-to-rest move."""
        return self.state(x, self.T)

    def summary(self) -> dict[str, float]:
        t = np.linspace(0, self.T, 3001)
        s = self.signals(t)
        return {"N": self.N, "truncation": self.truncation, "max_abs_f": float(np.abs(s.f).max()),
                "max_abs_f_dot": float(np.abs(s.f_dot).max()), "max_abs_f_ddot": float(np.abs(s.f_ddot).max()),
                "f_start": float(s.f[0]), "f_end": float(s.f[-1])}


def _scaled(values, T: float, N: int):
    """c_l T^(-2l) at the coefficients' precision, l = 0..N."""
    with mpmath.workdps(30):
        T2 = mpmath.mpf(T) ** 2
        return [values[l] / T2**l for l in range(N + 1)]


def _leibniz(source: FlatOutputSource, t_arg: np.ndarray, T: float, step: np.ndarray, order: int,
             sign: int) -> np.ndarray:
    """d^n/dtau^n [q(t_arg(tau)) step(tau)], t_arg = T tau (sign +1) or T (1 - tau) (sign -1)."""
    if isinstance(source, Constant):
        return source.value * step
    q = source.derivatives(t_arg, order)
    q = q * ((sign * T) ** np.arange(order + 1))[:, None]  # chain rule into tau
    out = np.zeros_like(step)
    for n in range(order + 1):
        binom = np.array([math.comb(n, i) for i in range(n + 1)], dtype=float)
        out[n] = (binom[:, None] * q[: n + 1] * step[n::-1]).sum(axis=0)
    return out


#: Every signal a plan delivers and the highest time derivative of it that anyone reads: f, f', f''
#: and the planner FMU's output derivatives up to order 3 of f'' (so f^(5)); tip and tip slope with
#: their FMU output derivatives up to order 3. N = "auto" holds its tolerance for each of them.
DELIVERED = {"input": 5, "tip": 3, "tip_slope": 3}


def _remainders(c_scaled: np.ndarray, P: np.ndarray, order: int, T: float) -> tuple[np.ndarray, float]:
    """rel[N] = (sum of the omitted terms' sizes + a geometric tail) / max|signal| for the signal
    sum_l c_l d^order/dt^order p^(2l), and max|signal|."""
    n = len(c_scaled)
    terms_ = c_scaled[:, None] * P[order::2][:n] / T**order
    sizes = np.abs(terms_).max(axis=1)
    peak = float(np.abs(terms_.sum(axis=0)).max())
    if not np.all(np.isfinite(sizes)) or not math.isfinite(peak):
        return np.full(n, math.inf), math.inf
    ratio = sizes[-1] / sizes[-2] if n >= 2 and sizes[-2] > 0 else (0.0 if sizes[-1] == 0 else math.inf)
    tail = sizes[-1] * ratio / (1 - ratio) if ratio < 1 else math.inf
    remainder = np.append(np.cumsum(sizes[::-1])[::-1][1:], 0.0) + tail  # remainder[N] = sum_{l>N}
    if peak == 0:
        return np.where(remainder == 0, 0.0, math.inf), 0.0
    return remainder / peak, peak


def make_plan(beam: Beam, transfer: Transfer, gf: GeneratingFunctions | None = None,
              n_max: int = AUTO_N_MAX) -> MotionPlan:
    """Plan the transfer: f(t) = sum_l c_l p^(2l)(t) for the beam's series coefficients c_l.

    N = "auto" picks the smallest N whose omitted terms are below ``transfer.tol`` of the signal's
    largest value for every delivered signal (``DELIVERED``: f to f^(5), tip and tip slope to their
    3rd derivatives: what the planner FMU outputs), and refuses if that takes more than ``n_max``
    terms. A fixed N is checked with the terms of ``gf`` beyond N (up to two) or a geometric tail: a
    series that has not converged to 1e-3 is an error, never a silently wrong plan.

    Parameters
    ----------
    beam : flatbeam.Beam
        The beam to move.
    transfer : flatbeam.Transfer
        The move: T, s, N, start and end.
    gf : flatbeam.symbolic.generating.GeneratingFunctions, optional
        Generating functions of ``beam`` computed before (:func:`flatbeam.generating_functions`); by
        default they are computed here (and remembered per process for a beam given by expressions).
    n_max : int
        The largest N that ``N = "auto"`` may choose.

    Returns
    -------
    flatbeam.MotionPlan
        The plan, with its N and the estimated truncation.

    Raises
    ------
    flatbeam.InputError
        The series does not converge or overflows for this T and s (a ``PlanError``: choose a longer
        T or a larger s).
    """
    N_req = transfer.N
    if N_req == "auto":
        N_top = n_max
    elif gf is not None and gf.N >= int(N_req):
        N_top = min(int(N_req) + 2, gf.N)  # a caller's gf is used as it is (its extra terms check N)
    else:
        # N terms (the plan's coefficients stay the series of N); the remainder is estimated from
        # the last ratio, so N = 0 and 1 are checked with two terms
        N_top = max(int(N_req), 2)
    if gf is None or gf.N < N_top:
        gf = generating_functions(beam, N=N_top, digits=30)
    co = gf.coefficients()
    T = transfer.T
    probe = MotionPlan(beam, transfer, co, N_top, float("nan"), np.zeros(0))
    # a uniform grid plus the step's own transition points, which a sharp step (s near 1) needs
    tau = np.union1d(np.linspace(0.0, 1.0, 1201), GevreyStep(1.0, transfer.s).transition_points())
    worst = np.zeros(N_top + 1)
    with np.errstate(over="ignore", invalid="ignore"):  # overflow is reported below, as an error
        P = probe.flat_output(tau * T, 2 * N_top + max(DELIVERED.values()))
        for name, top in DELIVERED.items():
            for order in range(top + 1):
                rel, _ = _remainders(probe._c[name], P, order, T)
                worst = np.maximum(worst, rel)
        sizes = _term_sizes(probe._c["input"], P)
        f_max = np.abs((probe._c["input"][:, None] * P[0::2][: N_top + 1]).sum(axis=0)).max()
    if not np.all(np.isfinite(sizes)):
        raise PlanError(f"the series for T = {T}, s = {transfer.s} overflows: choose a longer T or a larger s")
    if f_max == 0 and not sizes.any():  # nothing moves: the empty transfer is exact with one term
        return MotionPlan(beam, transfer, co, 0 if N_req == "auto" else int(N_req), 0.0, sizes)
    rel = worst
    if N_req == "auto":
        ok = np.nonzero(rel <= transfer.tol)[0]
        if ok.size == 0:
            raise PlanError(f"the series does not converge to tol = {transfer.tol:g} within N <= {n_max} "
                            f"for T = {T}, s = {transfer.s} (estimated remainder {rel[-1]:.2g} of the largest "
                            "signal value, f to f^(5), tip, tip slope): choose a longer T or a larger s")
        N = int(ok[0])
    else:
        N = int(N_req)
        if not np.isfinite(rel[N]) or rel[N] > 1e-3:
            what = (f"a remainder of about {rel[N]:.2g} of the largest signal value" if np.isfinite(rel[N])
                    else "terms that do not decrease")
            raise PlanError(f"transfer.N = {N} leaves {what} for T = {T}, s = {transfer.s}: the series has not "
                            "converged; choose a longer T or a larger s")
    return MotionPlan(beam, transfer, co, N, float(rel[N]), sizes)


def _term_sizes(c_scaled: np.ndarray, P: np.ndarray) -> np.ndarray:
    return np.abs(c_scaled[:, None] * P[0::2][: len(c_scaled)]).max(axis=1)
