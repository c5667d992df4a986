"""A plan driven through a plant, and the figures of merit of a transfer.

Residual vibration is what matters: after T the beam should rest in the end
state, so the largest tip deviation from the planned end position after T, and
the beam's energy at T relative to its largest value during the move, measure
how well the plan and the plant agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flatbeam.fmu_planner.planner import MotionPlan
from flatbeam.plant import BeamModel, simulate


def cart_signal(plan: MotionPlan):
    """t -> (f, f', f'') of the plan (held at the end values outside [0, T])."""
    def cart(t):
        s = plan.signals(np.atleast_1d(t))
        return s.f, s.f_dot, s.f_ddot

    return cart


@dataclass
class TransferMetrics:
    residual: float  # max |tip - planned end tip| for t > T  [m]
    tip_at_T: float  # [m]
    energy_ratio: float  # E(T) / max_t<=T E(t)
    max_abs_f: float  # [m]


def metrics(plan: MotionPlan, t: np.ndarray, tip: np.ndarray, energy: np.ndarray, f: np.ndarray) -> TransferMetrics:
    T = plan.T
    end_tip = float(plan.signals(np.array([T])).tip[0])
    after = t > T + 1e-12
    during = t <= T + 1e-12
    iT = int(np.argmin(np.abs(t - T)))
    peak = float(np.max(energy[during]))
    return TransferMetrics(residual=float(np.max(np.abs(tip[after] - end_tip))) if after.any() else float("nan"),
                           tip_at_T=float(tip[iT]), energy_ratio=float(energy[iT] / peak) if peak > 0 else 0.0,
                           max_abs_f=float(np.max(np.abs(f))))


def run_python_plant(plan: MotionPlan, model: BeamModel, after: float = 2.0, dt: float = 1e-3):
    """The plan through the Python reference plant, from the plan's start state, to T + after."""
    x = model.x
    start = plan.start_state(x)
    result = simulate(model, cart_signal(plan), plan.T + after, dt, w0=start["w"], w0_t=start["w_t"])
    return result, metrics(plan, result.t, result.tip, result.energy, result.f)
