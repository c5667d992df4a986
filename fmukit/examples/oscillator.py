"""Demo and template: n independent damped oscillators m x_i'' + c x_i' + k_i x_i = u.

It uses every part of the toolkit: a parameter family, a tunable parameter, a
calculated parameter family, Boolean and Integer variables, an input with
derivatives, states for Model Exchange, outputs with derivatives and an
internal C member. The C side is oscillator.c next to this file; a new model
copies both files and replaces the table and the five model_* functions.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .. import DefaultExperiment, ModelTable, build_fmu

MODEL_C = Path(__file__).with_name("oscillator.c")


def oscillator_table(stiffness: Sequence[float] = (1.0, 4.0, 9.0)) -> ModelTable:
    n = len(stiffness)
    t = ModelTable("oscillator",
                   description="Damped oscillators m x'' + c x' + k x = u (FMU toolkit demo)",
                   max_output_derivative_order=2, max_input_derivative_order=1,
                   default_experiment=DefaultExperiment(stop_time=10.0, step_size=0.01))
    t.parameter("m", 1.0, min=0.0, unit="kg", description="Mass of every oscillator")
    t.parameter("c", 0.4, min=0.0, max=1e6, unit="N.s/m", tunable=True,
                description="Damping coefficient")
    t.parameter("k", list(stiffness), size=n, min=0.0, unit="N/m", description="Stiffnesses")
    t.parameter("forced", True, type="Boolean", tunable=True, description="Whether u acts")
    t.parameter("dt_max", 1e-3, min=0.0, max=1.0, unit="s",
                description="Largest RK4 sub-step in Co-Simulation")
    t.calculated_parameter("omega", size=n, unit="rad/s",
                           description="Undamped natural frequencies sqrt(k/m)")
    t.input("u", 0.0, unit="N", description="Force on every oscillator")
    t.state("x", 1.0, size=n, causality="output", unit="m", description="Positions")
    t.state("v", 0.0, size=n, causality="output", unit="m/s", derivative_unit="m/s2",
            description="Velocities")
    t.output("energy", unit="J", description="Total mechanical energy")
    t.output("substeps", type="Integer", description="RK4 sub-steps taken (Co-Simulation)")
    t.internal("t_step", description="Start of the current step, where u_ders apply")
    return t


def build(out_path, fmi_version: int = 2, stiffness: Sequence[float] = (1.0, 4.0, 9.0), **options) -> Path:
    """The oscillator FMU; ``options`` as for :func:`fmukit.build_fmu` (``platforms``, ``cache``...)."""
    return build_fmu(oscillator_table(stiffness), [MODEL_C], out_path, fmi_version, **options)


def free_response(t, k: float, m: float = 1.0, c: float = 0.4, x0: float = 1.0, v0: float = 0.0):
    """Analytic x(t) and v(t) of one underdamped oscillator with u = 0 (t: float or array)."""
    gamma = c / (2 * m)
    wd = math.sqrt(k / m - gamma**2)
    a, b = x0, (v0 + gamma * x0) / wd
    e, cos, sin = np.exp(-gamma * t), np.cos(wd * t), np.sin(wd * t)
    x = e * (a * cos + b * sin)
    v = e * ((b * wd - gamma * a) * cos - (a * wd + gamma * b) * sin)
    return x, v
