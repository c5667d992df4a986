"""The plant FMU: the finite-difference beam of plant/fd.py as a self-contained C FMU
(FMI 2.0 Co-Simulation and Model Exchange in one FMU, or FMI 3.0 Co-Simulation).

The mesh (``n_intervals`` = N, so N + 1 nodes x_i = i h, h = L/N) is fixed at
export; everything else is a parameter whose start value comes from the beam:

- ``L``, ``m``, ``J``, ``rho[i]``, ``EI[i]`` (i = 1..N+1: node x_(i-1); FiniteDifferenceBeam's
  node values, so a segmented beam's steps are in them); for a beam with ``[[beam.mass]]``
  attachments also ``attachment_m[k]``, ``attachment_J[k]`` and ``attachment_node[k]`` (k = 1..A: the
  k-th point mass, its rotary inertia and its node, nodes 0..N-1, 0 adds to the tip mass and J; a
  rotary inertia gives the node's slope its own coordinate, as in plant/fd.py, with the physical states
  ``attachment_slope[k]``, ``attachment_slope_dot[k]`` and start values ``attachment_slope_start[k]``,
  ``attachment_slope_dot_start[k]``); fixed, in the ranges of
  :data:`BOUNDS` (every value in them works). J = 0 is allowed (the tip slope is then condensed, as in
  plant/fd.py), and so is a J too small to matter (below 1e-12 (m + rho[1] h/2) h^2: condensed too).
- the start state in the cart frame, so that the default (all zero) is the beam
  at rest wherever the cart is at initialization (input ``f``, start value
  ``f0``): ``deflection_start[i]`` = w(x_(i-1), 0) - f(0) and
  ``deflection_dot_start[i]`` = w_t(x_(i-1), 0) - f_t(0) for i = 1..N,
  ``slope_start`` = w_x(0, 0), ``slope_dot_start`` = w_xt(0, 0) (ignored if J = 0);
  :func:`start_parameters` fills them from a profile.
- ``dt``: the largest internal sub-step (tunable; s). A step is propagated exactly
  for its polynomial input (the modal propagation of plant.simulate, in C), so dt
  changes results only by rounding.
- ``node``: the node index 0..N whose displacement is the output ``w_node``
  (tunable; start value N/2, mid-span).

Inputs: the cart position ``f`` is the input, the one a master must connect; ``f_dot`` and ``f_ddot``
(and input derivatives) are optional and, where set, must be its derivatives. In Co-Simulation the beam
follows the cart's Taylor polynomial at the step start (cart.h): f'' from ``f_ddot`` where the master sets
it, else from f's input derivatives, else from a cubic through the last four samples of f (f' likewise);
higher orders from the input derivatives (up to order 3, e.g. d^k f_ddot/dt^k). After a step the inputs
hold their extrapolation to the step end. A master whose ``f_dot`` or ``f_ddot`` disagree with the samples
of f (the integral of the difference above half that of the values: units, a frozen f, another
trajectory) is refused at that step with a message. In Model Exchange the beam is driven by ``f``; ``f_dot``
enters the energy (and the modal damping), ``f_ddot`` the clamp shear and the modal plant's quasi-static
part. So the same cart motion gives the same beam in both interfaces, whichever of the inputs are wired.

Model Exchange comes in two forms (``model_exchange``, an export-time choice because the number
of states is structural; None: ``"modal"`` for FMI 2, ``"physical"`` for FMI 3, which is Co-Simulation only):

- ``"physical"`` (the paper's plant): the states are the FD coordinates q, q' as above (2N + 2 of
  them). Undamped with eigenvalues up to ~6e5 rad/s at N = 150: generic ME integrators fail on it;
  use Co-Simulation.
- ``"modal"`` (the FMI 2 default): the truncated modal plant. The states are the lowest ``me_modes``
  modes (default :data:`ME_MODES`) of the displacement relative to a frame that follows the cart from
  input event to input event, ``eta[k]`` = phi_k^T M (q - f_ref) / sqrt(M_total) in metres, and
  ``eta_dot[k]`` (relative to the frame's velocity v_ref); relative to the cart the mode is
  eta[k] + (gamma_k / sqrt(M_total)) (f - f_ref). A changed input asks for an event at the next
  completed integrator step (``ModelTable.input_events``), where the frame moves to the cart (f_ref = f,
  v_ref its mean velocity since the last event) and the states are reported changed, so the importer
  restarts CVode: the states stay of the size of the vibration (CVode's relative tolerance on the cart
  travel, 0.4 m, would be larger than the vibration), and no integrator history outlives an input change.
  The modes left out enter the outputs quasi-statically (mode-acceleration method), and a modal damping
  ratio ``damping`` (default 0) damps every mode's deformation. Co-Simulation propagates the same modes
  exactly, so both interfaces are the same plant; with all modes and damping 0 it is the full plant. ME
  derivatives cost O(me_modes). The states' nominals (:data:`MODAL_NOMINAL`) set an importer's absolute
  tolerance to resolve a micrometre of vibration.

Outputs: ``tip`` w(0, t), ``tip_slope`` w_x(0, t), ``w_node`` w(x_node, t),
``clamp_shear``, ``clamp_moment`` (signs as plant/model.py) and ``energy`` (the
cart-frame energy of BeamModel.energy). States: ``slope``, ``w[i]``
(= w(x_(i-1)), i = 1..N), ``slope_dot``, ``w_dot[i]``. Calculated parameter
``omega[k]``: the lowest N natural angular frequencies with the cart held.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from flatbeam.common import settings
from flatbeam.common.about import fmu_identity
from flatbeam.common.checks import finite, positive
from flatbeam.common.errors import InputError
from flatbeam.fmukit import BuildCache, DefaultExperiment, ModelTable, build_fmu
from flatbeam.fmukit.docs import Documentation
from flatbeam.fmukit.platforms import PLATFORM_NAMES
from flatbeam.symbolic.beam import Beam

from ..fd import FiniteDifferenceBeam

MODEL_IDENTIFIER = "flatbeam_plant"
C_DIR = Path(__file__).parent
MODEL_FILES = ("plant.c", "cart.c", "cart.h", "band_svd.c", "band_svd.h", "jacobi_svd.c", "jacobi_svd.h")
OUTPUTS = ("tip", "tip_slope", "w_node", "clamp_shear", "clamp_moment", "energy")
INPUTS = ("f", "f_dot", "f_ddot")
#: Model Exchange forms (see the module docstring)
MODEL_EXCHANGE = ("physical", "modal")
#: Default number of modes of the modal plant: for Problem 2 (N = 150) every output is within 5e-8 of
#: its range of the full plant's and the residual within 2e-12 of it (Problem 1: 1e-4); the 8th mode
#: of the experiment's beam is at 435 Hz (README, "Model Exchange that integrators can run").
ME_MODES = 8
#: Declared nominals of the modal states (m, m/s): the size of a vibration worth resolving, so that CVode's
#: absolute tolerance (relative tolerance times nominal: 1e-10 m at fmusim's default 1e-4) resolves it
MODAL_NOMINAL = (1e-6, 1e-4)
#: [min, max] of the modal damping ratio zeta (the damped oscillator's exact step needs zeta < 1)
DAMPING_RANGE = (0.0, 0.9)
#: DefaultExperiment tolerance of the modal plant: fmpy takes it as CVode's relative tolerance (README table)
ME_TOLERANCE = 1e-7
#: [min, max] of the tunable sub-step dt, enforced by the FMU: below 1 us a step needs too many
#: sub-steps, above 1 s a sub-step is longer than any communication step worth taking.
DT_RANGE = (1e-6, 1.0)
INPUT_DERIVATIVE_ORDER = 3  # f'' is a cubic within a step, as in plant.simulate
#: Declared [min, max] of the beam and start-state parameters: every value inside works (the modes of every
#: corner are computed, tests/test_plant_fmu.py), so the declared range is what the FMU accepts. Positive
#: minima: L, rho and EI enter as divisors; huge values would overflow the energy or the curvature rows.
BOUNDS = {"L": (1e-3, 1e3), "m": (0.0, 1e6), "J": (0.0, 1e6), "rho": (1e-6, 1e6),
          "EI": (1e-6, 1e9),
          "deflection_start": (-1e3, 1e3), "deflection_dot_start": (-1e6, 1e6),
          "slope_start": (-1e3, 1e3), "slope_dot_start": (-1e6, 1e6)}


def default_model_exchange(model_exchange: str | None, fmi_version: int) -> str:
    """None: the modal plant for FMI 2 (its ME runs in CVode at default settings), physical for FMI 3 (CS only)."""
    if model_exchange is None:
        return "modal" if fmi_version == 2 else "physical"
    return model_exchange


def check_model_exchange(model_exchange: str | None, me_modes, n_intervals: int, fmi_version: int) -> int | None:
    """The number of modal states (None for the physical form), checked."""
    model_exchange = default_model_exchange(model_exchange, fmi_version)
    if model_exchange not in MODEL_EXCHANGE:
        raise InputError(f"model_exchange = {model_exchange!r}: must be one of {', '.join(MODEL_EXCHANGE)}")
    if model_exchange == "physical":
        if me_modes is not None:
            raise InputError(f"me_modes = {me_modes!r}: only the modal Model Exchange has modes to choose "
                             "(model_exchange='modal')")
        return None
    if fmi_version != 2:
        raise InputError(f"model_exchange = 'modal' with fmi_version = {fmi_version}: the FMI 3 plant is "
                         "Co-Simulation only; use fmi_version = 2")
    if me_modes is None:
        me_modes = min(ME_MODES, n_intervals)
    if isinstance(me_modes, bool) or not isinstance(me_modes, int) or not 1 <= me_modes <= n_intervals:
        raise InputError(f"me_modes = {me_modes!r}: must be an integer in 1..{n_intervals} (n_intervals: with "
                         "J = 0 the beam has that many modes)")
    return me_modes


def check_bounds(model: FiniteDifferenceBeam) -> None:
    """The beam's values (the parameters' start values) inside BOUNDS, or an InputError naming the first outside."""
    model.rotary_attachments_off_steps("the plant FMU")  # its EI[i] is one value per node
    values = {"L": [model.L], "m": [model.m], "J": [model.J], "rho": model.node_rho, "EI": model.node_EI,
              "attachment_m": [m_a for _, m_a, _ in model.attachments],
              "attachment_J": [J_a for _, _, J_a in model.attachments]}
    for name, samples in values.items():
        # an attached mass and inertia have the tip's ranges
        lo, hi = BOUNDS[name if name in BOUNDS else name.removeprefix("attachment_")]
        bad = [float(v) for v in samples if not lo <= v <= hi]
        if bad:
            raise InputError(f"{name} = {bad[0]!r}: the plant FMU accepts [{lo:g}, {hi:g}] (plant.fmu.export.BOUNDS)")


def plant_table(model: FiniteDifferenceBeam, fmi_version: int = 2, *, dt: float = 1e-3,
                f0: float = 0.0, model_exchange: str | None = None, me_modes: int | None = None) -> ModelTable:
    """The variables of the plant FMU for ``model``: Co-Simulation, plus Model Exchange for FMI 2
    (``model_exchange``: "physical" or "modal" with ``me_modes`` modes, see the module docstring)."""
    N = model.n_intervals
    kept = check_model_exchange(model_exchange, me_modes, N, fmi_version)
    check_bounds(model)
    what = "Finite-difference" if kept is None else f"Modal ({kept} of the modes of a finite-difference"
    t = ModelTable(MODEL_IDENTIFIER, **fmu_identity(),
                   description=f"{what} model ({N} intervals){')' if kept else ''} of a non-uniform beam with tip "
                               "mass clamped to a moving cart; input: cart position f(t) (f_dot, f_ddot: optional, "
                               "its derivatives)",
                   model_exchange=fmi_version == 2, max_input_derivative_order=INPUT_DERIVATIVE_ORDER,
                   input_events=True,  # ME: masters that sample f between steps restart CVode at each change
                   default_experiment=DefaultExperiment(stop_time=3.0, step_size=dt,
                                                        tolerance=None if kept is None else ME_TOLERANCE))
    b = BOUNDS
    t.parameter("L", model.L, min=b["L"][0], max=b["L"][1], unit="m", description="Beam length")
    t.parameter("m", model.m, min=b["m"][0], max=b["m"][1], unit="kg", description="Tip mass")
    t.parameter("J", model.J, min=b["J"][0], max=b["J"][1], unit="kg.m2",
                description="Rotary inertia of the tip mass (below 1e-12 (m + rho[1] h/2) h^2 it is taken as 0)")
    t.parameter("rho", list(model.node_rho), size=N + 1, min=b["rho"][0], max=b["rho"][1], unit="kg/m",
                description="Mass per length of the cell of node x_(i-1) = (i-1) L/N (the two sides' mean at a step)")
    t.parameter("EI", list(model.node_EI), size=N + 1, min=b["EI"][0], max=b["EI"][1], unit="N.m2",
                description="Bending stiffness at node x_(i-1) = (i-1) L/N (at a step: the sides' harmonic mean)")
    attachments = model.attachments
    if attachments:  # a plain beam's FMU has none of these (and is the FMU it always was)
        t.parameter("attachment_m", [m_a for _, m_a, _ in attachments], size=len(attachments),
                    min=b["m"][0], max=b["m"][1], unit="kg",
                    description="Mass of the k-th [[beam.mass]] (a point mass on its node)")
        t.parameter("attachment_J", [J_a for _, _, J_a in attachments], size=len(attachments),
                    min=b["J"][0], max=b["J"][1], unit="kg.m2",
                    description="Rotary inertia of the k-th [[beam.mass]]: its node's slope is then a coordinate "
                                "(below 1e-12 (node mass) h^2 it is taken as 0; at node 0 it adds to J)")
        t.parameter("attachment_node", [node for node, _, _ in attachments], size=len(attachments),
                    type="Integer", min=0, max=N - 1,
                    description=f"Node index i (x_i = i L/N, 0..{N - 1}) of the k-th attached mass")
    t.parameter("deflection_start", 0.0, size=N, min=b["deflection_start"][0], max=b["deflection_start"][1],
                unit="m", description="w(x_(i-1), 0) - f(0): start displacement relative to the cart")
    t.parameter("deflection_dot_start", 0.0, size=N, min=b["deflection_dot_start"][0],
                max=b["deflection_dot_start"][1], unit="m/s",
                description="w_t(x_(i-1), 0) - f_t(0): start velocity relative to the cart")
    t.parameter("slope_start", 0.0, min=b["slope_start"][0], max=b["slope_start"][1], unit="rad",
                description="Tip slope w_x(0, 0) (ignored if J = 0)")
    t.parameter("slope_dot_start", 0.0, min=b["slope_dot_start"][0], max=b["slope_dot_start"][1], unit="rad/s",
                description="Tip slope rate w_xt(0, 0) (ignored if J = 0)")
    if attachments:
        t.parameter("attachment_slope_start", 0.0, size=len(attachments), min=b["slope_start"][0],
                    max=b["slope_start"][1], unit="rad",
                    description="Slope w_x(x_node, 0) at the k-th attachment (ignored if attachment_J[k] = 0)")
        t.parameter("attachment_slope_dot_start", 0.0, size=len(attachments), min=b["slope_dot_start"][0],
                    max=b["slope_dot_start"][1], unit="rad/s",
                    description="Its rate w_xt(x_node, 0) (ignored if attachment_J[k] = 0)")
    t.parameter("dt", dt, tunable=True, min=DT_RANGE[0], max=DT_RANGE[1], unit="s",
                description=f"Largest internal sub-step of a Co-Simulation step ({DT_RANGE[0]:g} to {DT_RANGE[1]:g} s; "
                            "one doStep takes at most 1e6 sub-steps)")
    t.parameter("node", N // 2, type="Integer", tunable=True, min=0, max=N,
                description=f"Node index i (x_i = i L/N, 0..{N}) of the output w_node")
    if kept is not None:
        t.parameter("damping", 0.0, min=DAMPING_RANGE[0], max=DAMPING_RANGE[1],
                    description=f"Modal damping ratio zeta of every mode ({DAMPING_RANGE[0]:g} to "
                                f"{DAMPING_RANGE[1]:g}; 0: undamped, the paper's plant)")
    t.calculated_parameter("omega", size=N, unit="rad/s",
                           description="Lowest natural angular frequencies with the cart held")
    t.input("f", f0, unit="m", display_unit="mm", description="Cart position")
    t.input("f_dot", 0.0, unit="m/s", description="Cart velocity (the derivative of f)")
    t.input("f_ddot", 0.0, unit="m/s2", description="Cart acceleration (the derivative of f_dot)")
    t.output("tip", unit="m", display_unit="mm", description="Tip position w(0, t)")
    t.output("tip_slope", unit="rad", display_unit="deg", description="Tip slope w_x(0, t) (small-angle, rad)")
    t.output("w_node", unit="m", display_unit="mm",
             description="Displacement w(x_node, t) at the node chosen by the parameter node")
    t.output("clamp_shear", unit="N", description="Shear (EI w_xx)_x(L, t); the cart exerts -clamp_shear")
    t.output("clamp_moment", unit="N.m", description="Bending moment EI(L) w_xx(L, t)")
    t.output("energy", unit="J", description="Kinetic plus strain energy in the cart frame")
    if kept is None:
        t.state("slope", unit="rad", description="Tip slope w_x(0, t) (= (w[2] - w[1])/h if J = 0)")
        t.state("w", size=N, unit="m", description="Displacement w(x_(i-1), t) of node i - 1")
        t.state("slope_dot", unit="rad/s", derivative_unit="rad/s2", description="Tip slope rate")
        t.state("w_dot", size=N, unit="m/s", derivative_unit="m/s2", description="Velocity of node i - 1")
        if attachments:
            t.state("attachment_slope", size=len(attachments), unit="rad",
                    description="Slope w_x at the k-th attachment's node (0 and held if attachment_J[k] = 0)")
            t.state("attachment_slope_dot", size=len(attachments), unit="rad/s", derivative_unit="rad/s2",
                    description="Its rate")
    else:
        # nominals of a vibration's size: an importer's absolute tolerance is its relative one times these
        t.state("eta", size=kept, unit="m", nominal=MODAL_NOMINAL[0],
                description="Mode k (ascending frequency) of the displacement relative to where the cart was at "
                            "the last input event (the start, in Co-Simulation): its M-orthonormal coordinate "
                            "phi_k^T M (q - f_ref) / sqrt(M_total), M_total the moving mass (tip mass and node "
                            "masses); relative to the cart now it is eta[k] + (gamma_k / sqrt(M_total)) (f - f_ref)")
        t.state("eta_dot", size=kept, unit="m/s", derivative_unit="m/s2", nominal=MODAL_NOMINAL[1],
                description="Its rate, relative to the cart's mean velocity before that event")
    n = N + 1 + len(attachments)  # the coordinates: tip slope, w_0..w_{N-1}, a slope per attachment
    t.internal("modes_valid", ctype="int", description="The modes belong to the beam_* parameters")
    t.internal("beam_L", description="L the modes were computed for")
    t.internal("beam_m", description="m the modes were computed for")
    t.internal("beam_J", description="J the modes were computed for")
    t.internal("beam_rho", shape=N + 1, description="rho the modes were computed for")
    t.internal("beam_EI", shape=N + 1, description="EI the modes were computed for")
    if attachments:
        t.internal("beam_attachment_m", shape=len(attachments), description="attachment_m the modes were computed for")
        t.internal("beam_attachment_node", ctype="int", shape=len(attachments),
                   description="attachment_node the modes were computed for")
        t.internal("beam_attachment_J", shape=len(attachments), description="attachment_J the modes were computed for")
    t.internal("h", description="Mesh spacing L/N")
    t.internal("mass", shape=n, description="Diagonal of M")
    t.internal("weight", shape=n, description="Strain weights W")
    t.internal("dcol", ctype="int", shape=4 * n, description="Curvature rows: the columns of row r at 4 r .. 4 r + 3")
    t.internal("dval", shape=(n, 4), description="Their values: kappa_r = sum_c dval[r][c] q[dcol[4 r + c]]")
    t.internal("n_modes", ctype="int", description="The active coordinates (N + 1, less the condensed slopes)")
    t.internal("freq", shape=n, description="omega_k ascending")
    t.internal("shape", shape=(n, n + n % 2),  # even rows: plant.c's reconstruction vectorizes
               description="Mode shapes phi_k (M-orthonormal), one per row, zero-padded")
    t.internal("gamma", shape=n, description="-phi_k^T M r: the modal load of f''")
    t.internal("z_re", shape=n, description="Re z_k = omega_k eta_k")
    t.internal("z_im", shape=n, description="Im z_k = eta_k'")
    t.internal("u", shape=n + 2, description="Cart-frame coordinates q - r f, padded with the clamp's two zeros")
    t.internal("u_dot", shape=n, description="Their rates q' - r f'")
    t.internal("modal", ctype="int", description="z is the state (Co-Simulation after a step)")
    t.internal("cart_t", shape=4, description="The last step starts (newest first, cart.c)")
    t.internal("cart_f", shape=4, description="f at those step starts")
    t.internal("cart_n", ctype="int", description="How many of them there are")
    t.internal("cart_left", shape=3, description="f, f_dot, f_ddot as the FMU left them after the last step")
    t.internal("cart_live", ctype="int", description="Bits 1, 2: the master sets f_dot, f_ddot")
    t.internal("cart_given", shape=2, description="f_dot, f_ddot at the last step start")
    t.internal("cart_given_live", ctype="int", description="cart_live at the last step start")
    t.internal("cart_error", shape=2, description="Integral of |sampled - given| of f_dot and f_ddot")
    t.internal("cart_scale", shape=2, description="Integral of the larger magnitude of the two")
    t.internal("table_dt", description="Sub-step the tables are for (0: none)")
    t.internal("rows", shape=(5, n),
               description="Coordinates 0, 1, 2 and curvatures N-1, N of Phi diag(1/omega): u_j = rows[j] . Re z")
    t.internal("node_row", shape=n, description="The same for the coordinate of the output node")
    t.internal("node_row_for", ctype="int", description="Node node_row is for (-1: none)")
    t.internal("rotation", shape=(n, 2), description="exp(-i omega_k dt)")
    t.internal("response_re", shape=(n, 4), description="Re of the responses to s^p/p! over a sub-step")
    t.internal("response_im", shape=(n, 4), description="Im of the responses to s^p/p! over a sub-step")
    if kept is not None:
        t.internal("state_scale", description="c = sqrt(M_total): eta_k = c eta[k]")
        t.internal("f_ref", description="The states' frame: the cart position at the last input event (ME)")
        t.internal("v_ref", description="The frame's velocity: the cart's mean velocity before that event")
        t.internal("t_ref", description="The time of that event")
        t.internal("load", shape=kept, description="gamma_k / c: the cart-frame mode is eta[k] + load[k] f")
        t.internal("modal_rows", shape=(5, kept), description="Coordinates 0, 1, 2, curvatures N-1, N per eta[k]")
        t.internal("static_row", shape=5, description="The same per f'' of the modes left out (quasi-static)")
        t.internal("node_static", description="The same for the coordinate of the output node")
        t.internal("static_energy", description="Strain energy of the modes left out per f''^2")
        t.internal("transition", shape=(kept, 4), description="Exact sub-step of (omega a, a') of each kept mode")
        t.internal("table_damping", description="Damping the tables are for")
    deps = plant_dependencies(N, len(attachments)) if kept is None else modal_dependencies(kept)
    for name, knowns in deps.items():
        t.depends(name, knowns)
    beam = ["L", "m", "J", *(f"{p}[{i}]" for p in ("rho", "EI") for i in range(1, N + 2)),
            *(f"attachment_{p}[{k}]" for p in ("m", "J", "node") for k in range(1, len(attachments) + 1))]
    for k in range(1, N + 1):
        t.depends(f"omega[{k}]", beam, initial=True)
    return t


def plant_dependencies(N: int, attachments: int = 0) -> dict[str, list[str]]:
    """What each output and state derivative depends on (ModelStructure), the union over Model Exchange
    and Co-Simulation before and after the first step (plant.c).

    Coordinates j = 0..N (0: the tip slope, j >= 1: the node x_(j-1), state w[j]); the cart frame
    u_j = w[j] - f (plant.c's cart_frame_state), padded with the clamp's u_(N+1) = u_(N+2) = 0, so a
    curvature kappa_i = band[i] . (u_i, u_i+1, u_i+2) depends on f only if it reaches the clamp
    (i >= N - 1): the second differences of the other rows cancel f. A row i of q'' = -M^-1 D^T W kappa
    depends on kappa_(i-2..i). After a Co-Simulation step the state is modal (cart frame): tip and
    w_node add f to it (plant.c's modal_outputs). The clamp shear has the term -rho_N h/2 f''; the
    energy is in the cart frame (u' = w_dot - f'). ``node`` is tunable, so w_node depends on every node.

    An attachment's slope ``attachment_slope[k]`` (a coordinate where it has inertia) enters the two
    one-sided curvature rows of its node, which may be any interior node (``attachment_node`` is a
    parameter): every node acceleration, the tip's and the clamp shear may depend on every attachment
    slope, and the slope's acceleration on every node (and f, at node N - 1).
    """
    def coordinate(j):
        return "slope" if j == 0 else f"w[{j}]"

    def curvature(i):  # the knowns of kappa_i
        return [coordinate(j) for j in range(i, min(i + 2, N) + 1)] + (["f"] if i >= N - 1 else [])

    def acceleration(j):  # the knowns of q''_j: rows kappa_(j-2..j)
        return {k for i in range(max(j - 2, 0), j + 1) for k in curvature(i)}

    states = ["slope", "slope_dot", *(f"w[{j}]" for j in range(1, N + 1)), *(f"w_dot[{j}]" for j in range(1, N + 1))]
    deps = {
        "tip": ["w[1]", "f"],
        "tip_slope": ["slope", "w[1]", "w[2]"],  # u_0, or (u_2 - u_1)/h with J = 0 (N >= 4: no clamp)
        "w_node": [*(f"w[{j}]" for j in range(1, N + 1)), "f"],
        "clamp_moment": curvature(N),
        "clamp_shear": sorted(set(curvature(N - 1) + curvature(N)) | {"f_ddot"}),
        "energy": [*states, "f", "f_dot"],
        "der(slope)": ["slope_dot"],
    }
    for j in range(1, N + 1):
        deps[f"der(w[{j}])"] = [f"w_dot[{j}]"]
        deps[f"der(w_dot[{j}])"] = sorted(acceleration(j))
    deps["der(slope_dot)"] = sorted(acceleration(0) | acceleration(1) | acceleration(2))  # J > 0 or J = 0
    slopes = [f"attachment_slope[{k}]" for k in range(1, attachments + 1)]
    if slopes:
        for name in [*(f"der(w_dot[{j}])" for j in range(1, N + 1)), "der(slope_dot)", "clamp_shear"]:
            deps[name] = sorted(set(deps[name]) | set(slopes))
        deps["energy"] = [*deps["energy"], *slopes, *(f"attachment_slope_dot[{k}]" for k in range(1, attachments + 1))]
        for k, slope in enumerate(slopes, start=1):
            deps[f"der({slope})"] = [f"attachment_slope_dot[{k}]"]
            deps[f"der(attachment_slope_dot[{k}])"] = [*(f"w[{j}]" for j in range(1, N + 1)), "f", slope]
    return deps


def modal_dependencies(kept: int) -> dict[str, list[str]]:
    """ModelStructure of the modal plant (plant.c, N_eta): the states are absolute, the outputs rows on the
    cart-frame modes a = eta + load f plus a quasi-static term in f'' (the modes left out; the clamp shear
    also has its -rho_N h/2 f''); tip and w_node add f; the energy is |a, a'|^2 (a' = eta_dot + load f_dot)
    plus the static term; a mode's acceleration depends on itself and f, and (damping) on its rate and f_dot."""
    eta = [f"eta[{k}]" for k in range(1, kept + 1)]
    rows = [*eta, "f", "f_ddot"]  # on the cart-frame a = eta + load f, plus the quasi-static term
    deps = {name: rows for name in ("tip", "tip_slope", "w_node", "clamp_moment", "clamp_shear")}
    deps["energy"] = [*rows, *(f"eta_dot[{k}]" for k in range(1, kept + 1)), "f_dot"]
    for k in range(1, kept + 1):
        deps[f"der(eta[{k}])"] = [f"eta_dot[{k}]"]
        deps[f"der(eta_dot[{k}])"] = [f"eta[{k}]", f"eta_dot[{k}]", "f", "f_dot"]  # f_dot: the damping's
    return deps


def start_parameters(model: FiniteDifferenceBeam, w, w_t, slope: float, slope_t: float, w_x=None, w_xt=None
                     ) -> dict[str, float]:
    """The start-state parameters of the profile w, w_t at the N + 1 nodes model.x (the
    clamp node x_N carries the cart's f(0), f_t(0)) with tip slope w_x(0, 0) and its rate; for a beam
    with attachments, the slopes w_x and their rates w_xt at the nodes give their attachment_slope_start,
    attachment_slope_dot_start (None: from the node values, as plant.simulate takes them from an array)."""
    from ..simulate import node_slopes

    n = model.n_intervals + 1
    w, w_t = np.asarray(w, dtype=float), np.asarray(w_t, dtype=float)
    if w.shape == (n,) and w_t.shape == (n,):
        w_x = node_slopes(w, model.h) if w_x is None else np.asarray(w_x, dtype=float)
        w_xt = node_slopes(w_t, model.h) if w_xt is None else np.asarray(w_xt, dtype=float)
    if any(np.shape(a) != (n,) for a in (w, w_t, w_x, w_xt)):
        raise InputError(f"w, w_t, w_x, w_xt have shapes {w.shape}, {w_t.shape}, {np.shape(w_x)}, {np.shape(w_xt)}: "
                         f"need ({n},), the nodes x_0..x_N")
    values = {"slope_start": float(slope), "slope_dot_start": float(slope_t)}
    for i in range(n - 1):
        values[f"deflection_start[{i + 1}]"] = float(w[i] - w[-1])
        values[f"deflection_dot_start[{i + 1}]"] = float(w_t[i] - w_t[-1])
    for k, (node, _, _) in enumerate(model.attachments, start=1):
        values[f"attachment_slope_start[{k}]"] = float(w_x[node])
        values[f"attachment_slope_dot_start[{k}]"] = float(w_xt[node])
    return values


def plant_documentation(model: FiniteDifferenceBeam, dt: float, f0: float, me_modes: int | None = None
                        ) -> Documentation:
    """documentation/index.html of the plant FMU: the beam it carries and its response to a cart move."""
    from ..inputs import smoothstep_cart
    from ..simulate import simulate

    omega = model.modes[0]
    move = smoothstep_cart(f0, f0 + 0.1, 1.0)
    run = simulate(model, move, 3.0, 0.005)
    carries = [("beam", repr(model.beam) if hasattr(model, "beam") else ""),
               ("mesh", f"{model.n_intervals} intervals, h = {model.L / model.n_intervals:.6g} m"),
               ("L, m, J", f"{model.L:.6g} m, {model.m:.6g} kg, {model.J:.6g} kg.m2"),
               ("lowest natural frequencies (cart held)",
                ", ".join(f"{w / (2 * np.pi):.5g} Hz" for w in omega[:5])),
               ("dt (start value)", f"{dt} s"), ("f (start value)", f"{f0} m")]
    if me_modes is not None:
        carries.append(("Model Exchange", f"modal: the lowest {me_modes} modes (up to "
                                          f"{omega[me_modes - 1] / (2 * np.pi):.5g} Hz), the others quasi-static"))
    return Documentation(
        summary=__doc__.split("\n\n")[0] + "\n\n" + "Connect f (the cart position) to a trajectory source; "
                "f_dot and f_ddot (the planner FMU's outputs of the same names) and input derivatives, where "
                "the master supports them (FMI 2), make a Co-Simulation step exact for the source's motion. "
                "Without them the FMU forms the acceleration from the samples of f.",
        carries=[c for c in carries if c[1]],
        plot={"f": (run.t, run.f), "tip": (run.t, run.tip), "clamp_shear": (run.t, run.clamp_shear)},
        plot_title="Response to a 0.1 m smoothstep cart move in 1 s (Python plant, not a plan: it keeps vibrating)",
        notes=("Model Exchange drives the beam by f; its eigenfrequencies reach about 1e5 rad/s, so "
               "use Co-Simulation (exact modal propagation per step) unless your solver handles stiff "
               "undamped systems, or export the modal plant (model_exchange='modal')." if me_modes is None else
               f"Model Exchange and Co-Simulation are the modal plant of the lowest {me_modes} modes, driven by "
               "the cart position f. CVode runs it at its default settings; give sampled inputs as held steps "
               "(input events at the sample times). Explicit Euler needs damping > 0 and a step below "
               f"2 damping / omega_{me_modes} (undamped, it grows at any step)."))


def build_plant_fmu(model: FiniteDifferenceBeam, out_path: str | os.PathLike, fmi_version: int = 2, *,
                    dt: float = 1e-3, f0: float = 0.0, platforms=None, model_exchange: str | None = None,
                    me_modes: int | None = None) -> Path:
    """Build, package and check the plant FMU of a finite-difference model (platforms: see fmukit.build_fmu;
    model_exchange, me_modes: see the module docstring)."""
    table = plant_table(model, fmi_version, dt=dt, f0=f0, model_exchange=model_exchange, me_modes=me_modes)
    kept = check_model_exchange(model_exchange, me_modes, model.n_intervals, fmi_version)
    return build_fmu(table, [C_DIR / f for f in MODEL_FILES], out_path, fmi_version,
                     platforms=settings.platforms(PLATFORM_NAMES) if platforms is None else platforms,
                     cache=BuildCache(settings.build_cache_dir(), settings.source_trees_dir()),
                     documentation=plant_documentation(model, dt, f0, kept), icon="plant")


def export_plant_fmu(out_path: str | os.PathLike, beam: Beam, n_intervals: int = 150, fmi_version: int = 2, *,
                     dt: float = 1e-3, f0: float = 0.0, platforms=None, model_exchange: str | None = None,
                     me_modes: int | None = None) -> Path:
    """Export the finite-difference beam as a self-contained C plant FMU (FMI 2: CS + ME, FMI 3: CS).

    The FMU carries L, m, J and ρ, EI at the nodes as parameters (one FMU serves every model error of
    its mesh); its Co-Simulation step is exact for the cart's Taylor polynomial over the step. It is
    compiled, validated with ``fmpy.validate_fmu`` and moved into place only when every step
    succeeded.

    Parameters
    ----------
    out_path : str or os.PathLike
        The ``.fmu`` to write (its folder must exist).
    beam : flatbeam.Beam
        The beam.
    n_intervals : int
        The mesh of :class:`flatbeam.FiniteDifferenceBeam` (4..2000).
    fmi_version : int
        2 or 3.
    dt : float
        Start value of the internal sub-step in s.
    f0 : float
        Start value of the cart position input in m.
    platforms : None, str or list of str
        None for every desktop platform of the standard, ``"host"`` for this machine only, or a list
        of platform names (``flatbeam.fmukit.platforms``).
    model_exchange : str, optional
        ``"physical"`` (the paper's plant: the FD coordinates, stiff) or ``"modal"`` (the truncated
        modal plant of ``me_modes`` modes with a damping parameter, which ordinary ME integrators
        run; FMI 2 only). None: ``"modal"`` for FMI 2, ``"physical"`` for FMI 3.
    me_modes : int, optional
        The modal plant's number of modes (default 8).

    Returns
    -------
    pathlib.Path
        The FMU's path.
    """
    if fmi_version not in (2, 3):
        raise InputError(f"fmi_version = {fmi_version!r}: must be 2 or 3")
    dt, f0 = positive("dt", dt, unit="seconds"), finite("f0", f0)
    if not DT_RANGE[0] <= dt <= DT_RANGE[1]:
        raise InputError(f"dt = {dt!r}: must be in [{DT_RANGE[0]:g}, {DT_RANGE[1]:g}] (seconds)")
    model = FiniteDifferenceBeam(beam, n_intervals)
    check_model_exchange(model_exchange, me_modes, model.n_intervals, fmi_version)
    return build_plant_fmu(model, out_path, fmi_version, dt=dt, f0=f0, platforms=platforms,
                           model_exchange=model_exchange, me_modes=me_modes)
