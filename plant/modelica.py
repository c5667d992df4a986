r"""Modelica export of the finite-difference plant (the scheme of :mod:`plant.fd`).

``export_modelica`` writes one self-contained ``.mo`` file, a package that needs no
Modelica Standard Library:

* ``<package>.Units``: the SI types of the interface (quantity and unit attributes).
* ``<package>.Plant``: the finite-difference beam. Parameters n, L, m, J, the nodal
  ``rho[n + 1]`` and ``EI[n + 1]`` (the beam's values as defaults, so changing n needs
  new arrays) and the initial cart position f0 (the beam starts at rest there).
  Inputs: the cart position f, which is all the scheme needs, and its derivatives
  f_dot and f_ddot, which enter only the energy (measured in the cart frame) and the
  clamp shear (the half cell at the clamp moves with the cart). Outputs: tip, tip_slope,
  the node displacements w[n + 1] (w[n + 1] = f), clamp_shear, clamp_moment, energy,
  with the definitions and signs of :mod:`plant.model` and :mod:`plant.fd`.
* ``<package>.Examples.RestToRest``: the plant driven by the degree-7 smoothstep of
  :func:`plant.inputs.smoothstep_cart`, written in Modelica.

Modelica arrays start at 1: ``w[i]`` is the node x[i] = (i - 1) h, i.e. w_{i-1} of the
:mod:`plant.fd` docstring.
"""

from __future__ import annotations

import re
from pathlib import Path

from flatbeam.common.checks import finite, positive
from flatbeam.common.errors import InputError
from flatbeam.common.files import atomic_write

from .fd import FiniteDifferenceBeam

_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_KEYWORDS = frozenset(
    "algorithm and annotation block break class connect connector constant constrainedby der discrete each "
    "else elseif elsewhen encapsulated end enumeration equation expandable extends external false final flow "
    "for function if import impure in initial inner input loop model not operator or outer output package "
    "parameter partial protected public pure record redeclare replaceable return stream then true type when "
    "while within".split())
_VALUES_PER_LINE = 6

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

# The two ways the tip slope enters: a state of the tip inertia J > 0, or (J = 0) fixed by M[1] = 0,
# the static condensation of plant.fd.
_TIP_INERTIA = {
    True: {
        "J": ('parameter Units.MomentOfInertia J = {J} '
              '"Moment of inertia of the tip mass (> 0: a beam with J = 0 exports with the slope as a constraint)"'),
        "rate": '    Units.AngularVelocity tip_rate "der(tip_slope)";\n',
        "initial": "    tip_slope = 0;\n    tip_rate = 0;\n",
        "equations": ("    M[1] = 2 * EI[1] * (w[2] - w[1] - h * tip_slope) / h^2\n"
                      '      "ghost node w[0] = w[2] - 2 h tip_slope (central slope at the tip)";\n'
                      "    der(tip_slope) = tip_rate;\n"
                      '    J * der(tip_rate) = M[1] "tip inertia";\n'),
        "kinetic": "0.5 * J * tip_rate^2 + ",
    },
    False: {
        "J": ('final parameter Units.MomentOfInertia J = 0 '
              '"Moment of inertia of the tip mass (zero: the tip slope follows from M[1] = 0)"'),
        "rate": "",
        "initial": "",
        "equations": ('    M[1] = 0 "no tip inertia: the tip carries no moment";\n'
                      '    tip_slope = (w[2] - w[1]) / h "M[1] = 0 solved for the slope";\n'),
        "kinetic": "",
    },
}

# x is a linspace, not {(i - 1) * h for i in 1:n + 1}: the `modelica` toolchain of the tests cannot size a
# comprehension by a parameter of a component.
_PLANT = """\
  model Plant "Finite-difference beam with tip mass (m, J) at x = 0, clamped to the cart at x = L"
    parameter Integer n(min = 4) = {n} "Number of mesh intervals";
    parameter Units.Length L = {L} "Beam length";
    parameter Units.Mass m = {m} "Tip mass";
    {J_declaration};
    parameter Units.LinearDensity rho[n + 1] = {rho}
      "Mass per unit length at the nodes x[i] (beam: rho(x) = {rho_text})";
    parameter Units.BendingStiffness EI[n + 1] = {EI}
      "Bending stiffness at the nodes x[i] (beam: EI(x) = {EI_text})";
    parameter Units.Length f0 = {f0} "Cart position at t = 0, where the beam starts at rest (must equal f(0))";
    final parameter Units.Length h = L / n "Mesh width";
    final parameter Units.Length x[n + 1] = linspace(0, L, n + 1) "Node positions, x[1] = 0 (tip)";

    input Units.Length f "Cart position f(t) = w(L, t)";
    input Units.Velocity f_dot "Cart velocity der(f) (enters the energy only)";
    input Units.Acceleration f_ddot "Cart acceleration der(f_dot) (enters the clamp shear only)";

    output Units.Length w[n + 1] "Node displacements w(x[i], t); w[n + 1] = f";
    output Units.Length tip "Tip position w(0, t)";
    output Units.Angle tip_slope "Tip slope w_x(0, t)";
    output Units.Force clamp_shear "Shear force (EI w_xx)_x at the clamp; the cart exerts -clamp_shear on the beam";
    output Units.BendingMoment clamp_moment "Bending moment EI w_xx at the clamp";
    output Units.Energy energy "Kinetic plus strain energy relative to the cart (conserved while f_ddot = 0)";

    Units.Velocity v[n] "Node velocities der(w[i]), i < n + 1";
{rate}    Units.BendingMoment M[n + 1] "Nodal bending moments EI w_xx (second differences)";
  initial equation
    for i in 1:n loop
      w[i] = f0;
      v[i] = 0;
    end for;
{initial}  equation
    w[n + 1] = f "clamp: the last node moves with the cart";
{equations}    for i in 2:n loop
      M[i] = EI[i] * (w[i - 1] - 2 * w[i] + w[i + 1]) / h^2;
    end for;
    M[n + 1] = 2 * EI[n + 1] * (w[n] - f) / h^2 "ghost node w[n + 2] = w[n] (zero slope at the clamp)";
    for i in 1:n loop
      der(w[i]) = v[i];
    end for;
    (m + rho[1] * h / 2) * der(v[1]) = -(M[2] - M[1]) / h "tip mass and the half cell [0, h/2]";
    for i in 2:n loop
      rho[i] * h * der(v[i]) = -(M[i - 1] - 2 * M[i] + M[i + 1]) / h;
    end for;
    tip = w[1];
    clamp_moment = M[n + 1];
    clamp_shear = (M[n + 1] - M[n]) / h - rho[n + 1] * h / 2 * f_ddot "the half cell [L - h/2, L] moves with the cart";
    // trapezoidal energies of the scheme, velocities relative to the cart
    energy = {kinetic}0.5 * (m + rho[1] * h / 2) * (v[1] - f_dot)^2
      + 0.5 * h * sum(rho[i] * (v[i] - f_dot)^2 for i in 2:n)
      + 0.5 * h * (0.5 * M[1]^2 / EI[1] + sum(M[i]^2 / EI[i] for i in 2:n) + 0.5 * M[n + 1]^2 / EI[n + 1]);
  end Plant;
"""

_EXAMPLES = """\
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


def _number(value: float) -> str:
    """Shortest round-trip decimal, which is also a Modelica literal (no inf/nan reach here)."""
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def _array(values) -> str:
    """A Modelica array literal, wrapped for reading."""
    rows = [", ".join(_number(v) for v in values[k:k + _VALUES_PER_LINE])
            for k in range(0, len(values), _VALUES_PER_LINE)]
    return "{" + ",\n        ".join(rows) + "}"


def _description(text: str) -> str:
    """Safe inside a Modelica string."""
    return text.replace("\\", "\\\\").replace('"', "'")


def modelica_text(beam, n_intervals: int = 150, *, package: str = "FlatBeam", f0: float = 0.0,
                  move_from: float = 0.4, move_to: float = 0.0, move_time: float = 3.0,
                  stop_time: float = 4.0) -> str:
    """The Modelica package as text; see :func:`export_modelica`."""
    if not isinstance(package, str) or not _IDENTIFIER.match(package) or package in _KEYWORDS:
        raise InputError(f"package = {package!r}: must be a Modelica identifier (letters, digits, _; not a keyword)")
    f0 = finite("f0", f0)
    move_from, move_to = finite("move_from", move_from), finite("move_to", move_to)
    move_time, stop_time = positive("move_time", move_time), positive("stop_time", stop_time)
    model = FiniteDifferenceBeam(beam, n_intervals)  # validates n_intervals and samples rho, EI like the plant
    rho, EI = model.sample("rho", model.x), model.sample("EI", model.x)
    tip = _TIP_INERTIA[model.J > 0]
    plant = _PLANT.format(
        n=model.n_intervals, L=_number(model.L), m=_number(model.m), f0=_number(f0),
        J_declaration=tip["J"].format(J=_number(model.J)),
        rho=_array(rho), EI=_array(EI),
        rho_text=_description(str(beam.rho)), EI_text=_description(str(beam.EI)),
        rate=tip["rate"], initial=tip["initial"], equations=tip["equations"], kinetic=tip["kinetic"])
    examples = _EXAMPLES.format(f_start=_number(move_from), f_end=_number(move_to), T=_number(move_time),
                                stop_time=_number(stop_time))
    header = ("// Generated by flatbeam (plant.modelica.export_modelica): the finite-difference beam of plant.fd\n"
              f"// on {model.n_intervals} intervals. To change the beam, export again rather than edit this file.\n")
    return (f'{header}package {package} "Non-uniform Euler-Bernoulli beam with a tip mass on a moving cart '
            f'(finite differences, h = L/n)"\n{_UNITS}\n{plant}\n{examples}end {package};\n')


def export_modelica(out_path, beam, n_intervals: int = 150, **options) -> Path:
    """Write the plant as a Modelica package to ``out_path``, atomically; returns the path.

    beam:        a :class:`symbolic.beam.Beam` (L, m, J, rho_at, EI_at).
    n_intervals: the mesh, as in :class:`plant.fd.FiniteDifferenceBeam` (>= 4).
    options:     ``package`` (the package name, default "FlatBeam"), ``f0`` (default of the
                 plant's initial cart position), and the example's move: ``move_from``,
                 ``move_to``, ``move_time`` (s) and ``stop_time`` (s).
    Raises InputError (a ValueError) naming the offending argument; nothing is written then.
    """
    text = modelica_text(beam, n_intervals, **options)
    return atomic_write(out_path, text.encode("utf-8"))
