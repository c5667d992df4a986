r"""Modelica export of the finite-difference plant (the scheme of :mod:`plant.fd`).

``export_modelica`` writes one ``.mo`` file with two top-level packages:

* ``<package>``: self-contained, no Modelica Standard Library (for tools without it).

  - ``Units``: the SI types of the interface (quantity and unit attributes).
  - ``Plant``: the finite-difference beam. Parameters n, L, m, J, the nodal ``rho[n + 1]`` and
    ``EI[n + 1]`` (the beam's values as defaults, so changing n needs new arrays) and the initial
    cart position f0 (the beam starts at rest there). Inputs: the cart position f, which is all the
    scheme needs, and its derivatives f_dot and f_ddot, which enter only the energy (measured in the
    cart frame) and the clamp shear (the half cell at the clamp moves with the cart). Outputs: tip,
    tip_slope, the node displacements w[n + 1] (w[n + 1] = f), clamp_shear, clamp_moment, energy,
    with the definitions and signs of :mod:`plant.model` and :mod:`plant.fd`.
  - ``Examples.RestToRest``: the plant driven by the degree-7 smoothstep of
    :func:`plant.inputs.smoothstep_cart`, written in Modelica.

* ``<package>MSL``: the same beam for models built from the MSL 4.1.0 (``uses`` annotation), with
  ``Modelica.Units.SI`` types.

  - ``Plant``: the cart clamp is a ``Modelica.Mechanics.Translational.Interfaces.Flange_a``: the
    cart position f is ``flange.s`` (f_dot, f_ddot its derivatives) and ``flange.f`` is the force of
    the cart on the beam, minus the clamp shear (the beam's reaction on the cart is -flange.f). Same
    parameters (f0: where the flange starts) and outputs
    (w, tip, tip_slope, clamp_moment, energy).
  - ``Examples.PlannedMove`` (when a plan is given): the plan as ``Examples.PlanTable``, the samples
    (f, f', f'') on the plan's uniform grid with the quintic Hermite interpolant in between, the input
    of :class:`plant.simulate.CartSamples`, through ``Sources.Position(exact = true)``. The table is a
    balanced tree of if-expressions over literal coefficients (the `modelica` toolchain of the tests can
    index an array only by a constant, and it differentiates the table twice).
  - ``Examples.RestToRest``: the smoothstep move through ``Sources.Position(exact = true)``.
  - ``Examples.ForceDrivenCart``: a force pulse, ``Sources.Force`` -> ``Components.Mass`` (the cart)
    -> the beam.

Modelica arrays start at 1: ``w[i]`` is the node x[i] = (i - 1) h, i.e. w_{i-1} of the
:mod:`plant.fd` docstring.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from flatbeam.common.checks import finite, positive
from flatbeam.common.errors import InputError
from flatbeam.common.files import atomic_write

from .fd import FiniteDifferenceBeam
from .modelica_text import (
    SELF_CONTAINED_TYPES,
    SI_TYPES,
    beam_fields,
    declarations,
    equation_lines,
    initial_section,
    number,
)
from .simulate import CartSamples

_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_KEYWORDS = frozenset(
    "algorithm and annotation block break class connect connector constant constrainedby der discrete each "
    "else elseif elsewhen encapsulated end enumeration equation expandable extends external false final flow "
    "for function if import impure in initial inner input loop model not operator or outer output package "
    "parameter partial protected public pure record redeclare replaceable return stream then true type when "
    "while within".split())
MSL_VERSION = "4.1.0"
MSL_SUFFIX = "MSL"  # the flange package is <package>MSL
_CART_MASS, _PULSE_PEAK = 1.0, 1.0  # kg, N: ForceDrivenCart's defaults, for the user to replace

_UNITS = """\
  package Units "SI types of the interface"
    type Length = Real(final quantity = "Length", final unit = "m");
    type Velocity = Real(final quantity = "Velocity", final unit = "m/s");
    type Acceleration = Real(final quantity = "Acceleration", final unit = "m/s2");
    type Angle = Real(final quantity = "Angle", final unit = "rad");
    type AngularVelocity = Real(final quantity = "AngularVelocity", final unit = "rad/s");
    type Time = Real(final quantity = "Time", final unit = "s");
    type Mass = Real(final quantity = "Mass", final unit = "kg", min = 0);
    type MomentOfInertia = Real(final quantity = "MomentOfInertia", final unit = "kg.m2", min = 0);
    type LinearDensity = Real(final quantity = "LinearDensity", final unit = "kg/m", min = 0);
    type BendingStiffness = Real(final quantity = "BendingStiffness", final unit = "N.m2", min = 0);
    type Force = Real(final quantity = "Force", final unit = "N");
    type BendingMoment = Real(final quantity = "Torque", final unit = "N.m");
    type Energy = Real(final quantity = "Energy", final unit = "J");
  end Units;
"""

_SIGNAL_PLANT = """\
  model Plant "Finite-difference beam with tip mass (m, J) at x = 0, clamped to the cart at x = L"
{parameters}\
    parameter Units.Length f0 = {f0} "Cart position at t = 0, where the beam starts at rest (must equal f(0))";
{derived}
    input Units.Length f "Cart position f(t) = w(L, t)";
    input Units.Velocity f_dot "Cart velocity der(f) (enters the energy only)";
    input Units.Acceleration f_ddot "Cart acceleration der(f_dot) (enters the clamp shear only)";

{outputs}\
    output Units.Force clamp_shear "Shear force (EI w_xx)_x at the clamp; the cart exerts -clamp_shear on the beam";
{moment_and_energy}
{states}{initial}  equation
{equations}\
    clamp_shear = {clamp_shear} "the half cell [L - h/2, L] moves with the cart";
  end Plant;
"""

_SIGNAL_EXAMPLES = """\
  package Examples "Test models"
    model RestToRest "Rest-to-rest cart move by the degree-7 smoothstep (not a flat plan: the beam keeps vibrating)"
      parameter Units.Length f_start = {f_start} "Cart position before the move";
      parameter Units.Length f_end = {f_end} "Cart position after the move";
      parameter Units.Time T = {T} "Duration of the move";
      Plant plant(f0 = f_start) "The beam, at rest at f_start";
      Real s "Normalized time of the move, held at 1 after it";
    equation
      s = if time < T then time / T else 1;
      // S(s) = 35 s^4 - 84 s^5 + 70 s^6 - 20 s^7: f' to f''' vanish at both ends
      plant.f = f_start + (f_end - f_start) * s^4 * (35 - 84 * s + 70 * s^2 - 20 * s^3);
      plant.f_dot = (f_end - f_start) / T * s^3 * (140 - 420 * s + 420 * s^2 - 140 * s^3);
      plant.f_ddot = (f_end - f_start) / T^2 * s^2 * (420 - 1680 * s + 2100 * s^2 - 840 * s^3);
      annotation(experiment(StopTime = {stop_time}, Tolerance = 1e-8));
    end RestToRest;
  end Examples;
"""

_FLANGE_DOCUMENTATION = """\
<html>
<p>The finite-difference beam of flatbeam (tip mass at x = 0, clamp at x = L) with the clamp as a
translational flange: the cart position is <code>f = flange.s</code>, its velocity and acceleration are
der(f) and der(der(f)), and <code>flange.f</code> is the force of the cart on the beam (minus the clamp
shear, the rate of change of the beam's momentum); the beam's reaction on the cart is
<code>-flange.f</code>. The beam starts at rest and straight at f0, which must be the flange's initial position.</p>
<p>Sources that drive it well: <code>Sources.Position(exact = true)</code> fed by a signal with two
derivatives (<code>Examples.PlannedMove</code>, the planner's move as a table, where the export was given a
plan; <code>Examples.RestToRest</code>), and a
force on the cart, <code>Sources.Force</code> on a <code>Components.Mass</code> connected to this flange
(<code>Examples.ForceDrivenCart</code>). <code>Position(exact = false)</code>, the MSL default, filters the
reference by a second-order Bessel filter (f_crit): the beam then follows the filtered, delayed move, and a
flat plan no longer brings it to rest. A force straight on this flange, without a cart mass, is not a drive:
the beam alone then carries it.</p>
</html>"""

_FLANGE_PLANT = """\
  model Plant "Finite-difference beam with tip mass (m, J) at x = 0, clamped at x = L to the cart's flange"
{parameters}\
    parameter SI.Length f0 = {f0} "Flange position at t = 0, where the beam starts at rest (must equal flange.s(0))";
{derived}
    Modelica.Mechanics.Translational.Interfaces.Flange_a flange
      "The clamp: flange.s = f = w(L, t); flange.f = -clamp shear, the cart's force on the beam";
    SI.Length f "Cart position flange.s";
    SI.Velocity f_dot "Cart velocity der(f) (enters the energy)";
    SI.Acceleration f_ddot "Cart acceleration der(f_dot) (enters the flange force)";

{outputs}{moment_and_energy}
{states}{initial}  equation
    f = flange.s;
    f_dot = der(f);
    f_ddot = der(f_dot);
{equations}\
    flange.f = -({clamp_shear}) "the half cell [L - h/2, L] moves with the cart";
    annotation(Documentation(info = "{documentation}"));
  end Plant;
"""

_PLANNED = """\
    block PlanTable "The planned cart motion: f, f', f'' of the plan at its step dt, quintic Hermite in between"
      extends Modelica.Blocks.Interfaces.SO(y(unit = "m"));
      final parameter SI.Time dt = {dt} "Step of the plan's samples, from t = 0 to {t_end} s ({samples} samples)";
      final parameter SI.Length f_start = {f_start} "Cart position at t = 0";
    protected
      constant SI.Length metre = 1 "The coefficients of the table are in metres";
      final parameter SI.Frequency rate = 1 / dt "1 / dt";
    equation
      // On each step [t_k, t_k + dt], y = metre * (c0 + c1 s + ... + c5 s^5) with s = (time - t_k) / dt: the
      // quintic with the plan's f, f', f'' at both ends, the interpolant of flatbeam's plant.CartSamples
      // (c0 = f(t_k), c1 = f'(t_k) dt, c2 = f''(t_k) dt^2 / 2). Before t = 0 the first step's quintic, after
      // the last sample its Taylor polynomial of degree 2 (constant for a plan that ends at rest). The pieces
      // join with f, f', f'' continuous: twice differentiable, as Position(exact = true) needs.
      y = {tree};
    end PlanTable;

    model PlannedMove "The planned cart motion through Sources.Position(exact = true) into the beam's flange"
      PlanTable plan "The planner's samples of f, f', f''";
      Modelica.Mechanics.Translational.Sources.Position position(exact = true)
        "Exact: the flange follows the plan (exact = false would filter it)";
      Plant plant(f0 = plan.f_start) "The beam, at rest where the plan starts";
    equation
      connect(plan.y, position.s_ref);
      connect(position.flange, plant.flange);
      annotation(experiment(StopTime = {stop_time}, Tolerance = 1e-8));
    end PlannedMove;

"""

_FLANGE_EXAMPLES = """\
  package Examples "Models to copy: a position-driven and a force-driven cart"
{planned}\
    model RestToRest "The smoothstep move of the signal package's example through Sources.Position(exact = true)"
      parameter SI.Length f_start = {f_start} "Cart position before the move";
      parameter SI.Length f_end = {f_end} "Cart position after the move";
      parameter SI.Time T = {T} "Duration of the move";
      Real s = if time < T then time / T else 1 "Normalized time of the move, held at 1 after it";
      Modelica.Blocks.Sources.RealExpression move(
        y = f_start + (f_end - f_start) * s^4 * (35 - 84 * s + 70 * s^2 - 20 * s^3))
        "S(s) = 35 s^4 - 84 s^5 + 70 s^6 - 20 s^7: f' to f''' vanish at both ends";
      Modelica.Mechanics.Translational.Sources.Position position(exact = true) "The flange follows the move";
      Plant plant(f0 = f_start) "The beam, at rest at f_start";
    equation
      connect(move.y, position.s_ref);
      connect(position.flange, plant.flange);
      annotation(experiment(StopTime = {stop_time}, Tolerance = 1e-8));
    end RestToRest;

    model ForceDrivenCart "A force on the cart, Sources.Force -> Components.Mass -> the beam: the drive's view"
      parameter SI.Length f_start = {f_start} "Cart position at t = 0";
      parameter SI.Mass m_cart = {m_cart} "Mass of the cart";
      parameter SI.Force F = {force} "Peak of the force pulse F sin(pi t / T)^2 (impulse F T / 2)";
      parameter SI.Time T = {T} "Duration of the pulse";
      Modelica.Blocks.Sources.RealExpression push(
        y = if time < T then F * sin(Modelica.Constants.pi * time / T)^2 else 0)
        "The drive's force; replace it by the drive model";
      Modelica.Mechanics.Translational.Sources.Force force "The drive's force on the cart";
      Modelica.Mechanics.Translational.Components.Mass cart(m = m_cart, s(start = f_start, fixed = true),
        v(start = 0, fixed = true)) "The cart; the beam's reaction on it is -plant.flange.f";
      Plant plant(f0 = f_start) "The beam, at rest on the cart";
    equation
      connect(push.y, force.f);
      connect(force.flange, cart.flange_a);
      connect(cart.flange_b, plant.flange);
      annotation(experiment(StopTime = {stop_time}, Tolerance = 1e-8));
    end ForceDrivenCart;
  end Examples;
"""


def _package_name(package) -> str:
    if not isinstance(package, str) or not _IDENTIFIER.match(package) or package in _KEYWORDS:
        raise InputError(f"package = {package!r}: must be a Modelica identifier (letters, digits, _; not a keyword)")
    return package


def _checked_plan(plan) -> CartSamples | None:
    if plan is None:
        return None
    if not isinstance(plan, CartSamples):
        raise InputError(f"plan = {plan!r}: must be a plant.CartSamples (f, f', f'' on a time grid) or None")
    if plan.t[0] != 0.0:
        raise InputError(f"plan t[0] = {plan.t[0]!r}: must be 0 (the examples start at time 0)")
    for name in ("f_t", "f_tt"):  # the plant starts at rest: a plan that starts moving needs another start
        values = getattr(plan, name)
        if abs(values[0]) > 1e-9 * np.max(np.abs(values)):
            raise InputError(f"plan {name}[0] = {float(values[0])!r}: must be 0 (the exported plant starts at rest, "
                             "so the plan must start from rest)")
    steps = np.diff(plan.t)
    if np.max(np.abs(steps - steps[0])) > 1e-9 * steps[0]:
        raise InputError(f"plan steps = {float(steps.min())!r} .. {float(steps.max())!r} s: must be one step dt "
                         "(the plan sampled on a uniform grid)")
    return plan


def _quintic(plan: CartSamples, k: int) -> list[float]:
    """Coefficients of s^0..s^5, s = (time - t[k]) / dt, of the quintic with the plan's f, f', f'' at both ends."""
    dt = plan.t[k + 1] - plan.t[k]
    f0, d0, a0 = plan.f[k], plan.f_t[k] * dt, plan.f_tt[k] * dt**2 / 2
    jump, d1, a1 = plan.f[k + 1] - f0, plan.f_t[k + 1] * dt, plan.f_tt[k + 1] * dt**2 / 2
    c3 = 10 * jump - 6 * d0 - 4 * d1 - 3 * a0 + a1
    c4 = -15 * jump + 8 * d0 + 7 * d1 + 3 * a0 - 2 * a1
    c5 = 6 * jump - 3 * d0 - 3 * d1 - a0 + a1
    return [f0, d0, a0, c3, c4, c5]


def _horner(coefficients, t_k: float) -> str:
    """metre * (c0 + s * (c1 + s * (...))), s = (time - t_k) / dt, as text (a product, not a quotient:
    its time derivatives, which the toolchain forms, stay small)."""
    s = f"(time - {number(t_k)}) * rate"
    text = number(coefficients[-1])
    for c in reversed(coefficients[:-1]):
        text = f"{number(c)} + {s} * ({text})"
    return f"metre * ({text})"


def _piece(plan: CartSamples, k: int) -> str:
    """The step from t[k] to t[k + 1]; after the last sample, its Taylor polynomial of degree 2."""
    if k == plan.t.size - 1:
        dt = plan.t[-1] - plan.t[-2]
        return _horner([plan.f[-1], plan.f_t[-1] * dt, plan.f_tt[-1] * dt**2 / 2], plan.t[-1])
    return _horner(_quintic(plan, k), plan.t[k])


def _tree(plan: CartSamples, first: int, last: int, indent: int) -> str:
    """The pieces first..last as a balanced tree of if-expressions, so that its depth grows like log2 of
    the number of steps. noEvent: the pieces join with f, f', f'' continuous, so a joint needs no event,
    and an event indicator per joint makes a long table slow to simulate."""
    if first == last:
        return _piece(plan, first)
    middle = (first + last + 1) // 2
    inner, outer = "\n" + " " * (indent + 2), "\n" + " " * indent
    return (f"if noEvent(time < {number(plan.t[middle])}) then{inner}{_tree(plan, first, middle - 1, indent + 2)}"
            f"{outer}else{inner}{_tree(plan, middle, last, indent + 2)}")


def _planned(plan: CartSamples | None, stop_time: float) -> str:
    """PlanTable and PlannedMove, or nothing without a plan."""
    if plan is None:
        return ""
    values = {"{samples}": str(plan.t.size), "{t_end}": number(plan.t_end), "{dt}": number(plan.t[1]),
              "{f_start}": number(plan.f[0]), "{stop_time}": number(max(stop_time, plan.t_end)),
              "{tree}": _tree(plan, 0, plan.t.size - 1, 8)}
    text = _PLANNED
    for key, value in values.items():
        text = text.replace(key, value)
    return text


def _signal_package(package: str, fields: dict, f0: float, move: dict) -> str:
    parts = declarations(fields, SELF_CONTAINED_TYPES)
    plant = _SIGNAL_PLANT.format(**parts, f0=number(f0), initial=initial_section(fields, "f0"),
                                 equations=equation_lines(fields), clamp_shear=fields["clamp_shear"])
    examples = _SIGNAL_EXAMPLES.format(**move)
    return (f'package {package} "Non-uniform Euler-Bernoulli beam with a tip mass on a moving cart '
            f'(finite differences, h = L/n)"\n{_UNITS}\n{plant}\n{examples}end {package};\n')


def _flange_package(package: str, fields: dict, f0: float, move: dict, plan: CartSamples | None) -> str:
    parts = declarations(fields, SI_TYPES)
    plant = _FLANGE_PLANT.format(**parts, f0=number(f0), initial=initial_section(fields, "f0"),
                                 equations=equation_lines(fields), clamp_shear=fields["clamp_shear"],
                                 documentation=_FLANGE_DOCUMENTATION.replace('"', "'"))
    examples = _FLANGE_EXAMPLES.format(**move, planned=_planned(plan, float(move["stop_time"])),
                                       m_cart=number(_CART_MASS), force=number(_PULSE_PEAK))
    name = package + MSL_SUFFIX
    return (f'package {name} "The beam of {package} with a translational flange at the clamp, for models '
            f'of the Modelica Standard Library {MSL_VERSION}"\n'
            "  import SI = Modelica.Units.SI;\n"
            '  type BendingStiffness = Real(final quantity = "BendingStiffness", final unit = "N.m2", min = 0)\n'
            '    "EI (Modelica.Units.SI has no type for it)";\n\n'
            f"{plant}\n{examples}  annotation(uses(Modelica(version = \"{MSL_VERSION}\")));\nend {name};\n")


def modelica_text(beam, n_intervals: int = 150, *, package: str = "FlatBeam", f0: float = 0.0,
                  move_from: float = 0.4, move_to: float = 0.0, move_time: float = 3.0,
                  stop_time: float = 4.0, plan: CartSamples | None = None) -> str:
    """The Modelica file as text; see :func:`export_modelica`."""
    package = _package_name(package)
    f0 = finite("f0", f0)
    move_from, move_to = finite("move_from", move_from), finite("move_to", move_to)
    move_time, stop_time = positive("move_time", move_time), positive("stop_time", stop_time)
    plan = _checked_plan(plan)
    model = FiniteDifferenceBeam(beam, n_intervals)  # validates n_intervals and samples rho, EI like the plant
    fields = beam_fields(model, beam)
    move = {"f_start": number(move_from), "f_end": number(move_to), "T": number(move_time),
            "stop_time": number(stop_time)}
    header = ("// Generated by flatbeam (plant.modelica.export_modelica): the finite-difference beam of plant.fd\n"
              f"// on {model.n_intervals} intervals. To change the beam, export again rather than edit this file.\n"
              f"// {package} needs no library; {package}{MSL_SUFFIX} uses the Modelica Standard Library "
              f"{MSL_VERSION}.\n")
    return f"{header}{_signal_package(package, fields, f0, move)}\n{_flange_package(package, fields, f0, move, plan)}"


def export_modelica(out_path, beam, n_intervals: int = 150, **options) -> Path:
    """Write the plant as Modelica to ``out_path``, atomically; returns the path.

    Parameters
    ----------
    out_path : str or os.PathLike
        The ``.mo`` file; it holds two packages, ``<package>`` (self-contained, signal inputs) and
        ``<package>MSL`` (a translational flange, for the MSL 4.1.0).
    beam : flatbeam.Beam
        The beam (L, m, J, and ρ, EI at the nodes).
    n_intervals : int
        The mesh, as in :class:`flatbeam.FiniteDifferenceBeam` (>= 4).
    **options
        ``package`` (the package name, default "FlatBeam"), ``f0`` (default of the signal plant's
        initial cart position), the smoothstep examples' move: ``move_from``, ``move_to``,
        ``move_time`` (s) and ``stop_time`` (s), and ``plan``: a
        ``flatbeam.plant.simulate.CartSamples`` of the planned move starting at t = 0 (the planner's
        f, f', f'' on a uniform grid, starting from rest), written as
        ``<package>MSL.Examples.PlannedMove``.

    Returns
    -------
    pathlib.Path
        The file's path.

    Raises
    ------
    flatbeam.InputError
        Naming the offending argument; nothing is written then.
    """
    text = modelica_text(beam, n_intervals, **options)
    return atomic_write(out_path, text.encode("utf-8"))
