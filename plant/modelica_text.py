"""Text pieces shared by both Modelica packages of :mod:`plant.modelica`: literals, and the
finite-difference beam's declarations and equations, written once over a table of type names
(the self-contained package's ``Units.*``, the MSL package's ``Modelica.Units.SI`` types).
"""

from __future__ import annotations

_VALUES_PER_LINE = 6

# Type names of the self-contained package (its own Units) and of the MSL package (SI, which has
# no bending stiffness: that package declares its own type beside the SI ones).
SELF_CONTAINED_TYPES = {name: f"Units.{name}" for name in (
    "Length", "Velocity", "Acceleration", "Angle", "AngularVelocity", "Time", "Mass", "MomentOfInertia",
    "LinearDensity", "BendingStiffness", "Force", "BendingMoment", "Energy")}
SI_TYPES = {**{name: f"SI.{name}" for name in SELF_CONTAINED_TYPES},
            "BendingStiffness": "BendingStiffness", "BendingMoment": "SI.Torque"}


def number(value: float) -> str:
    """Shortest round-trip decimal, which is also a Modelica literal (no inf/nan reach here)."""
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def array(values, indent: int = 8) -> str:
    """A Modelica array literal, wrapped for reading."""
    rows = [", ".join(number(v) for v in values[k:k + _VALUES_PER_LINE])
            for k in range(0, len(values), _VALUES_PER_LINE)]
    return "{" + (",\n" + " " * indent).join(rows) + "}"


def description(text: str) -> str:
    """Safe inside a Modelica string."""
    return text.replace("\\", "\\\\").replace('"', "'")


# The two ways the tip slope enters: a state of the tip inertia J > 0, or (J = 0) fixed by M[1] = 0,
# the static condensation of plant.fd.
TIP_INERTIA = {
    True: {
        "J": ('parameter {MomentOfInertia} J = {J} '
              '"Moment of inertia of the tip mass (> 0: a beam with J = 0 exports with the slope as a constraint)"'),
        "rate": '    {AngularVelocity} tip_rate "der(tip_slope)";\n',
        "initial": "    tip_slope = 0;\n    tip_rate = 0;\n",
        "equations": ("    M[1] = 2 * EI[1] * (w[2] - w[1] - h * tip_slope) / h^2\n"
                      '      "ghost node w[0] = w[2] - 2 h tip_slope (central slope at the tip)";\n'
                      "    der(tip_slope) = tip_rate;\n"
                      '    J * der(tip_rate) = M[1] "tip inertia";\n'),
        "kinetic": "0.5 * J * tip_rate^2 + ",
    },
    False: {
        "J": ('final parameter {MomentOfInertia} J = 0 '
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
_PARAMETERS = """\
    parameter Integer n(min = 4) = {n} "Number of mesh intervals";
    parameter {Length} L = {L} "Beam length";
    parameter {Mass} m = {m} "Tip mass";
    {J_declaration};
    parameter {LinearDensity} rho[n + 1] = {rho}
      "Mass per unit length at the nodes x[i] (beam: rho(x) = {rho_text})";
    parameter {BendingStiffness} EI[n + 1] = {EI}
      "Bending stiffness at the nodes x[i] (beam: EI(x) = {EI_text})";
"""

_DERIVED = """\
    final parameter {Length} h = L / n "Mesh width";
    final parameter {Length} x[n + 1] = linspace(0, L, n + 1) "Node positions, x[1] = 0 (tip)";
"""

_OUTPUTS = """\
    output {Length} w[n + 1] "Node displacements w(x[i], t); w[n + 1] = f";
    output {Length} tip "Tip position w(0, t)";
    output {Angle} tip_slope "Tip slope w_x(0, t)";
"""

_MOMENT_AND_ENERGY = """\
    output {BendingMoment} clamp_moment "Bending moment EI w_xx at the clamp";
    output {Energy} energy "Kinetic plus strain energy relative to the cart (conserved while f_ddot = 0)";
"""

_STATES = """\
    {Velocity} v[n] "Node velocities der(w[i]), i < n + 1";
{rate}    {BendingMoment} M[n + 1] "Nodal bending moments EI w_xx (second differences)";
"""

_INITIAL = """\
  initial equation
    for i in 1:n loop
      w[i] = {start};
      v[i] = 0;
    end for;
{initial}"""

_EQUATIONS = """\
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
    // trapezoidal energies of the scheme, velocities relative to the cart
    energy = {kinetic}0.5 * (m + rho[1] * h / 2) * (v[1] - f_dot)^2
      + 0.5 * h * sum(rho[i] * (v[i] - f_dot)^2 for i in 2:n)
      + 0.5 * h * (0.5 * M[1]^2 / EI[1] + sum(M[i]^2 / EI[i] for i in 2:n) + 0.5 * M[n + 1]^2 / EI[n + 1]);
"""

# The shear at the clamp, (EI w_xx)_x: the half cell [L - h/2, L] moves with the cart.
CLAMP_SHEAR = "(M[n + 1] - M[n]) / h - rho[n + 1] * h / 2 * f_ddot"


def beam_fields(model, beam) -> dict:
    """The values of the beam and mesh a plant's text needs, as Modelica text."""
    rho, EI = model.nodal_parameters("the Modelica export", slopes=True)  # steps and attached masses included
    tip = TIP_INERTIA[model.J > 0]
    rotary = [(node + 1, J_a) for node, J_a in model.rotary_attachments]  # (index p of w[p], J)
    return {"n": model.n_intervals, "L": number(model.L), "m": number(model.m), "J": number(model.J),
            "J_template": tip["J"], "rho": array(rho), "EI": array(EI),
            "rho_text": description(str(beam.rho)), "EI_text": description(str(beam.EI)),
            "rate": tip["rate"], "initial": tip["initial"] + _rotary_initial(rotary), "equations": tip["equations"],
            "kinetic": tip["kinetic"], "rotary": rotary, "x": list(model.x),
            "clamp_shear": _clamp_shear(rotary, model.n_intervals)}


# An attached rotary inertia J_k at node w[p] (plant.fd's _split_rows): its slope theta_k is a state, and the
# node's moment splits into those of its two half cells, Mm_k on the tip side and Mp_k on the clamp side,
#   Mm_k = 2 EI[p] (w[p - 1] - w[p] + h theta_k) / h^2,   Mp_k = 2 EI[p] (w[p + 1] - w[p] - h theta_k) / h^2,
# J_k theta_k'' = Mp_k - Mm_k; in the neighbours' equations Mm_k stands for M[p] on the tip side, Mp_k on the
# clamp side, and the node's own 2 M[p] is Mm_k + Mp_k. The energy has h (Mm_k^2 + Mp_k^2) / (4 EI[p]) for the
# cell's h M[p]^2 / (2 EI[p]). Literal indices: the test toolchain indexes arrays only by constants.

def _rotary_parameters(rotary, x) -> str:
    return "".join(f'    parameter {{MomentOfInertia}} J_attached_{k} = {number(J)}\n'
                   f'      "Rotary inertia of the attachment at x = {x[p - 1]:.6g} (node w[{p}])";\n'
                   for k, (p, J) in enumerate(rotary, start=1))


def _rotary_states(rotary) -> str:
    return "".join(f'    {{Angle}} theta_attached_{k} "Slope w_x at node w[{p}], the attachment\'s rotation";\n'
                   f'    {{AngularVelocity}} rate_attached_{k} "der(theta_attached_{k})";\n'
                   f'    {{BendingMoment}} Mm_{k} "Moment of the tip-side half cell of node w[{p}]";\n'
                   f'    {{BendingMoment}} Mp_{k} "Moment of the clamp-side half cell of node w[{p}]";\n'
                   for k, (p, _) in enumerate(rotary, start=1))


def _rotary_initial(rotary) -> str:
    return "".join(f"    theta_attached_{k} = 0;\n    rate_attached_{k} = 0;\n" for k in range(1, len(rotary) + 1))


def _sides(rotary):
    """Node index p -> (its tip-side moment, its clamp-side moment) as Modelica names."""
    return {p: (f"Mm_{k}", f"Mp_{k}") for k, (p, _) in enumerate(rotary, start=1)}


def _clamp_shear(rotary, n: int) -> str:
    before = _sides(rotary).get(n, (f"M[{n}]",))[0] if rotary else "M[n]"
    return CLAMP_SHEAR.replace("M[n]", before)


def _rotary_motion(rotary, n: int) -> str:
    """The node equations with the split moments: explicit lines next to each attachment, loops elsewhere."""
    sides = _sides(rotary)

    def tip_side(i):
        return sides[i][0] if i in sides else f"M[{i}]"

    def clamp_side(i):
        return sides[i][1] if i in sides else f"M[{i}]"

    lines = [f"    (m + rho[1] * h / 2) * der(v[1]) = -({tip_side(2)} - M[1]) / h "
             '"tip mass and the half cell [0, h/2]";']
    special = sorted({j for p in sides for j in (p - 1, p, p + 1) if 2 <= j <= n})
    start = 2
    for j in [*special, n + 1]:
        if j > start:
            lines += [f"    for i in {start}:{j - 1} loop",
                      "      rho[i] * h * der(v[i]) = -(M[i - 1] - 2 * M[i] + M[i + 1]) / h;", "    end for;"]
        if j <= n:
            lines.append(f"    rho[{j}] * h * der(v[{j}]) = -({clamp_side(j - 1)} - {tip_side(j)} - {clamp_side(j)} "
                         f"+ {tip_side(j + 1)}) / h;")
        start = j + 1
    for k, (p, _) in enumerate(rotary, start=1):
        lines += [f"    Mm_{k} = 2 * EI[{p}] * (w[{p - 1}] - w[{p}] + h * theta_attached_{k}) / h^2;",
                  f"    Mp_{k} = 2 * EI[{p}] * (w[{p + 1}] - w[{p}] - h * theta_attached_{k}) / h^2;",
                  f"    der(theta_attached_{k}) = rate_attached_{k};",
                  f'    J_attached_{k} * der(rate_attached_{k}) = Mp_{k} - Mm_{k} "the attachment\'s rotary inertia";']
    return "\n".join(lines) + "\n"


def _rotary_energy(rotary) -> str:
    kinetic = "".join(f"\n      + 0.5 * J_attached_{k} * rate_attached_{k}^2" for k in range(1, len(rotary) + 1))
    strain = "".join(f"\n      + 0.5 * h * ((Mm_{k}^2 + Mp_{k}^2) / 2 - M[{p}]^2) / EI[{p}]"
                     for k, (p, _) in enumerate(rotary, start=1))
    return kinetic + strain


def _typed(text: str, types: dict) -> str:
    """Type placeholders such as {Length} replaced, every other brace kept."""
    for key, name in types.items():
        text = text.replace("{" + key + "}", name)
    return text


def declarations(fields: dict, types: dict) -> dict:
    """The plant's declaration blocks for one table of type names: parameters, derived, outputs, states."""
    values = {**fields, "J_declaration": _typed(fields["J_template"], types).format(J=fields["J"])}
    parameters = _typed(_PARAMETERS, types).format(**values)
    parameters += _typed(_rotary_parameters(fields["rotary"], fields["x"]), types)
    states = _typed(_STATES, types).replace("{rate}", _typed(fields["rate"], types))
    return {"parameters": parameters, "derived": _typed(_DERIVED, types), "outputs": _typed(_OUTPUTS, types),
            "moment_and_energy": _typed(_MOMENT_AND_ENERGY, types),
            "states": states + _typed(_rotary_states(fields["rotary"]), types)}


def initial_section(fields: dict, start: str) -> str:
    """The initial equations: the beam at rest and straight at ``start`` (the name of the start position)."""
    return _INITIAL.replace("{start}", start).replace("{initial}", fields["initial"])


_MOTION = """\
    (m + rho[1] * h / 2) * der(v[1]) = -(M[2] - M[1]) / h "tip mass and the half cell [0, h/2]";
    for i in 2:n loop
      rho[i] * h * der(v[i]) = -(M[i - 1] - 2 * M[i] + M[i + 1]) / h;
    end for;
"""
_ENERGY_END = "0.5 * M[n + 1]^2 / EI[n + 1]);\n"


def equation_lines(fields: dict) -> str:
    """The scheme's equations, without the clamp shear (each plant states its own use of it)."""
    text = _EQUATIONS.replace("{equations}", fields["equations"]).replace("{kinetic}", fields["kinetic"])
    rotary = fields["rotary"]
    if rotary:  # the attachments' slopes: split moments next to them, their kinetic and strain energy
        assert text.count(_MOTION) == 1 and text.count(_ENERGY_END) == 1
        text = text.replace(_MOTION, _rotary_motion(rotary, fields["n"]))
        text = text.replace(_ENERGY_END, _ENERGY_END[:-2] + _rotary_energy(rotary) + ";\n")
    return text
