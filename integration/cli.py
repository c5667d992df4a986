"""The ``flatbeam`` command line: plan a moving beam's cart trajectory and export it as FMUs.

Exit status: 0 success, 2 a bad input or a failed computation (one line on stderr naming the
parameter and the rule; nothing is written), 3 a check that ran and failed (a limit VIOLATED, a
regression out of tolerance), 1 an internal error (a bug: please report it; FLATBEAM_DEBUG=1
shows the traceback), 130 interrupted (nothing written either).
"""

from __future__ import annotations

import argparse
import inspect
import json
import sys
import tempfile
import warnings
from pathlib import Path

# blas first, before anything imports numpy: one BLAS thread for the command line (common/blas.py says why)
from flatbeam.common import blas, settings  # noqa: F401  (blas: imported for that effect)
from flatbeam.common.checks import positive
from flatbeam.common.errors import (
    EXIT_INPUT,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    FlatbeamError,
    InputError,
)
from flatbeam.common.files import (
    distinct_outputs,
    staged,
    staged_folder,
    writable_folder,
    writable_path,
)
from flatbeam.symbolic.beam import Beam
from flatbeam.symbolic.generating import generating_functions

from . import config
from .coefficients_output import coefficients_json, print_coefficients
from .progress import Progress

#: The largest plant mesh the CLI builds: the plant's dense matrices grow like n^2 (n = 100000
#: would need ~75 GiB); 2000 intervals (h = L/2000) take ~100 MB and minutes to build.
MAX_MESH_INTERVALS = 2000
MIN_MESH_INTERVALS = 4
DEFAULT_DT = 0.001
#: The files a command reads and writes, by argparse name (for distinct_outputs).
INPUT_OPTIONS = {"config": "--config", "study": "STUDY"}
OUTPUT_OPTIONS = {"out": "OUT", "csv": "--csv", "plot": "--plot", "write_transfer": "--write-transfer",
                  "cross_check": "--cross-check"}
#: numpy's floating-point warnings: an overflow that no range check caught is an error, not a
#: warning beside a wrong table (messages as numpy words them)
FLOAT_WARNINGS = r"(overflow|invalid value) encountered"


def version() -> str:
    try:
        from importlib.metadata import PackageNotFoundError
        from importlib.metadata import version as _version

        return _version("flatbeam")
    except PackageNotFoundError:  # running from a source tree that is not installed
        return "unknown (not installed)"


def mesh(args) -> int:
    n = args.n
    if not MIN_MESH_INTERVALS <= n <= MAX_MESH_INTERVALS:
        raise InputError(f"-n = {n}: the plant mesh must have {MIN_MESH_INTERVALS} to {MAX_MESH_INTERVALS} "
                         "intervals (memory grows like n^2)")
    return n


def _beam(args) -> Beam:
    return config.of_args(args).beam if args.config else Beam.experiment()


def _plan_inputs(args):
    from flatbeam.fmu_planner.planner import problem

    if getattr(args, "problem", None) is not None and args.config:
        raise InputError("give --problem or --config, not both")
    if args.config:
        return config.of_args(args).problem
    return problem(args.problem if getattr(args, "problem", None) is not None else 2)


def _make_plan(beam, transfer, progress):
    from flatbeam.fmu_planner.planner import make_plan

    progress(f"plan (generating functions and series, N = {transfer.N})")
    return make_plan(beam, transfer)


# -- commands ----------------------------------------------------------------------------------
def cmd_coefficients(args, progress) -> int:
    beam = _beam(args)
    gf = generating_functions(beam, N=args.N, digits=args.digits, progress=progress)
    if args.latex is not None:
        progress(f"LaTeX of g_{args.latex}, h_{args.latex}")
        text = gf.latex(args.latex)
        progress.close()
        if args.json:
            g, _, h = text.partition("\n\nh_")
            json.dump({"k": args.latex, "method": gf.methods[args.latex] if args.latex <= gf.N else None,
                       "latex": text, "g": g, "h": "h_" + h}, sys.stdout, indent=1)
            print()
        else:
            print(text)
        return 0
    co = gf.coefficients()
    progress.close()
    if args.json:
        json.dump(coefficients_json(beam, gf, co, args.digits), sys.stdout, indent=1)
        print()
    else:
        print_coefficients(beam, gf, co, args.digits)
    return 0


def cmd_plan(args, progress) -> int:
    import numpy as np

    dt_given = args.dt is not None
    args.dt = positive("--dt", args.dt if dt_given else DEFAULT_DT, unit="seconds")
    csv_path = writable_path(args.csv, "--csv") if args.csv else None
    png_path = writable_path(args.plot, "--plot") if args.plot else None
    beam, transfer = _plan_inputs(args)
    _check_steps(args.dt, dt_given, transfer.T)
    from flatbeam.integration import plan_limits  # limits, --fastest

    progress("limits and --fastest")
    transfer, plan = plan_limits.prepare(args, beam, transfer)
    plan = plan or _make_plan(beam, transfer, progress)
    n = _check_steps(args.dt, dt_given, transfer.T)
    t = np.linspace(0.0, transfer.T, n + 1)
    progress("signals on the output grid")
    sig = plan.signals(t)
    summary = plan.summary()
    progress.close()
    print(f"plan: T = {transfer.T} s, s = {transfer.s}, N = {plan.N} (omitted terms ~{plan.truncation:.1e} of the "
          "largest value of f..f^(5), tip, tip slope)")
    print(f"  max|f| = {summary['max_abs_f']:.4g} m, max|f'| = {summary['max_abs_f_dot']:.4g} m/s, "
          f"max|f''| = {summary['max_abs_f_ddot']:.4g} m/s^2")
    from flatbeam.integration.coefficients_output import segment_lines  # issue 25: the route per segment

    for line in segment_lines(beam, plan.coefficients.gf):
        print(f"  {line}")
    if csv_path:
        from flatbeam.integration.plots import write_csv

        write_csv(csv_path, {"t": sig.t, "f": sig.f, "f_dot": sig.f_dot, "f_ddot": sig.f_ddot, "tip": sig.tip})
        print(f"  wrote {csv_path}")
    if png_path:
        from flatbeam.integration.plots import plot_plan_detail

        label = Path(args.config).name if args.config else f"problem {args.problem or 2}"
        plot_plan_detail(png_path, [(label, plan)], limits=config.of_args(args).limits if args.config else None)
        print(f"  wrote {png_path}")
    return plan_limits.report(args, plan)


def _check_steps(dt: float, given: bool, T: float) -> int:
    """The output grid's steps over T: 2 .. 1e7; names --dt only if the user gave it."""
    n = int(round(T / dt))
    if not 2 <= n <= 10_000_000:
        what = f"--dt = {dt}" if given else f"transfer.T = {T} s with the default --dt = {dt}"
        raise InputError(f"{what}: gives {n} output steps over T = {T} s; allowed 2 .. 1e7 (choose --dt)")
    return n


def _check_cross_check(args) -> None:
    """--cross-check DIR: refused before anything is written when it cannot be honoured."""
    if args.cross_check:
        if args.fmi != 2:
            raise InputError("--cross-check: the FMI Cross-Check layout is for FMI 2 FMUs; export with --fmi 2")
        writable_folder(args.cross_check, "--cross-check")


def _cross_check(args, beam, transfer, progress, **fmus) -> None:
    """FMI Cross-Check artefacts of the exported FMU(s) (integration.crosscheck), if asked for."""
    if not args.cross_check:
        return
    from flatbeam.integration.crosscheck import for_export

    progress("cross-check references")
    with staged_folder(args.cross_check, "--cross-check") as part:  # DIR changes only if all of it is written
        folders = for_export(part, beam, transfer, n_intervals=getattr(args, "n", 150), **fmus)
    print(f"wrote cross-check artefacts to {len(folders)} folder(s) under {args.cross_check}")


def _platforms_label(args) -> str:
    """The platforms a build makes, as the FMU exports resolve their default (the environment, else all)."""
    from flatbeam.fmukit.platforms import PLATFORM_NAMES

    return args.platforms or settings.platforms(PLATFORM_NAMES)


def cmd_export_planner(args, progress) -> int:
    out = writable_path(args.out, "OUT")
    _check_cross_check(args)
    beam, transfer = _plan_inputs(args)
    from flatbeam.integration import export_planner  # every plan, limits checked, the motion block

    def cross_check(part):  # on the staged FMU: an existing OUT stays as it was if the cross-check fails
        _cross_check(args, beam, transfer, progress, planner_fmu=part)

    return export_planner.export(args, beam, transfer, out, progress, after=cross_check)


def _check_modal_options(args, n: int) -> None:
    """--model-exchange / --me-modes, named as the user typed them (plant.fmu checks them again)."""
    if args.me_modes is not None and args.model_exchange != "modal":
        raise InputError(f"--me-modes = {args.me_modes}: only the modal plant has modes to choose; name it with "
                         "them (--model-exchange modal)")
    if args.model_exchange == "modal" and args.fmi != 2:
        raise InputError(f"--model-exchange modal with --fmi {args.fmi}: the FMI 3 plant is Co-Simulation only; "
                         "use --fmi 2")
    if args.me_modes is not None and not 1 <= args.me_modes <= n:
        raise InputError(f"--me-modes = {args.me_modes}: must be in [1, {n}] (the mesh's -n = {n} intervals give "
                         f"{n} modes)")


def cmd_export_plant(args, progress) -> int:
    from flatbeam.plant.fmu import export_plant_fmu
    from flatbeam.plant.fmu.export import default_model_exchange

    out = writable_path(args.out, "OUT")
    n = mesh(args)
    _check_modal_options(args, n)
    beam = _beam(args)
    _check_cross_check(args)
    transfer = _plan_inputs(args)[1] if args.cross_check else None  # the cross-check's inputs, checked now
    progress(f"build the plant FMU ({n} intervals, FMI {args.fmi}, platforms: {_platforms_label(args)})")
    kind = default_model_exchange(args.model_exchange, args.fmi)
    with staged(out, "OUT") as part:  # an existing OUT stays as it was if the cross-check fails
        export_plant_fmu(part, beam, n_intervals=n, fmi_version=args.fmi, platforms=args.platforms,
                         model_exchange=kind, me_modes=args.me_modes)
        _cross_check(args, beam, transfer, progress, plant_fmu=part)
    progress.close()
    form = "" if kind == "physical" else f", modal plant of {args.me_modes or 'the default'} modes"
    print(f"wrote {out} (plant, FMI {args.fmi}, {n} intervals{form}, validated with fmpy)")
    return 0


#: Step of the plan table in the Modelica export's PlannedMove (10 ms: 1.1e-12 m in f, 1.1e-7 relative in
#: f'' from the quintic Hermite curve between samples, tests/test_modelica.py)
MODELICA_PLAN_STEP = 0.01


def _modelica_plan(args, progress):
    """The plan's f, f', f'' at MODELICA_PLAN_STEP for the PlannedMove example, or None for a plan that
    does not start at rest (the flange example starts the beam at rest)."""
    import numpy as np

    from flatbeam.plant.simulate import CartSamples

    beam, transfer = _plan_inputs(args)
    if not transfer.rest_to_rest:
        return None
    plan = _make_plan(beam, transfer, progress)
    t = np.linspace(0.0, transfer.T, int(round(transfer.T / MODELICA_PLAN_STEP)) + 1)
    s = plan.signals(t)
    return CartSamples(t, s.f, s.f_dot, s.f_ddot)


def cmd_export_modelica(args, progress) -> int:
    from flatbeam.plant.modelica import export_modelica

    out = writable_path(args.out, "OUT")
    n = mesh(args)
    beam = _beam(args)
    plan = _modelica_plan(args, progress)
    progress(f"Modelica package ({n} intervals)")
    path = export_modelica(out, beam, n_intervals=n, plan=plan)
    progress.close()
    planned = "PlannedMove, " if plan is not None else ""
    print(f"wrote {path} (package FlatBeam: Plant, Examples.RestToRest; package FlatBeamMSL: Plant, "
          f"Examples.{planned}RestToRest, ForceDrivenCart)")
    return 0


def cmd_export_system(args, progress) -> int:
    from flatbeam.integration.system import build_system, export_ssp

    out = writable_path(args.out, "OUT")
    n = mesh(args)
    _check_cross_check(args)
    beam, transfer = _plan_inputs(args)
    from flatbeam.integration import export_planner  # the plan's limits checked, exit 3 if violated

    progress("limits and --fastest")
    plan, status, motion = export_planner.system_plan(args, beam, transfer)
    if status:
        return status
    transfer = plan.transfer
    modal = args.model_exchange == "modal"
    with tempfile.TemporaryDirectory() as work:
        progress(f"build planner and plant FMUs (FMI {args.fmi}, {n} intervals, platforms: {_platforms_label(args)})")
        fmus = build_system(plan, work, n, fmi_version=args.fmi, platforms=args.platforms,
                            model_exchange=args.model_exchange, **motion)
        progress("SSP archive")
        with staged(out, "OUT") as part:  # an existing OUT stays as it was if the cross-check fails
            export_ssp(plan, fmus, part, interface="me" if modal else "cs")
            _cross_check(args, beam, transfer, progress, planner_fmu=fmus.planner, plant_fmu=fmus.plant)
    progress.close()
    kind = ", Model Exchange: modal plant in a CVode system" if modal else ""
    print(f"wrote {out} (SystemStructure.ssd, planner and plant FMUs (FMI {args.fmi}){kind}, "
          "plant start state bound)")
    return 0


def cmd_regression(args, progress) -> int:
    from flatbeam.integration.regression import run

    progress.close()  # regression prints its own progress per problem
    return run(update=args.update)


def cmd_reproduce(args, progress) -> int:
    from flatbeam.integration.reproduce import run

    out = writable_folder(args.out, "--out")  # reproduce creates only its own output folder
    found = config.of_args(args)
    if found is not None:
        found.problem  # a bad config fails before anything is created
    progress.close()  # reproduce prints its own steps
    # staged: a run that fails (or Ctrl-C) leaves the files of an earlier run in --out as they were
    with staged_folder(out, "--out") as part:
        run(part, found, compare=not args.no_compare, shown=out, platforms=args.platforms)
    return 0


# -- the parser --------------------------------------------------------------------------------
class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2) that point to the command's --help."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


_FORMATTER = argparse.RawDescriptionHelpFormatter


def _sub(sub, name, help, examples, **kw):
    return sub.add_parser(name, help=help, description=help[0].upper() + help[1:] + ".",
                          epilog="examples:\n" + "\n".join(f"  {e}" for e in examples),
                          formatter_class=_FORMATTER, **kw)


def _source(p, *, problem=True, transfer=True):
    grp = p.add_mutually_exclusive_group()
    if problem:
        grp.add_argument("--problem", type=int, choices=(1, 2),
                         help="the paper's Problem 1 (non-rest start) or 2 (rest 0.4 m -> 0) (default 2)")
    tables = "[beam] and [transfer] tables" if transfer else "a [beam] table"
    grp.add_argument("--config", metavar="FILE",
                     help=f"TOML file with {tables}; missing keys take Problem 2's values")


def _platform_options(p):
    p.add_argument("--platforms", metavar="LIST",
                   help="binaries to build: all (default), host, or a comma list of x86_64-linux, aarch64-linux, "
                        "x86_64-windows, x86_64-darwin, aarch64-darwin (FMI 2 names: linux64, win64, darwin64)")
    p.add_argument("--cross-check", metavar="DIR",
                   help="also write FMI Cross-Check artefacts (FMI 2: references, options, README) under DIR")


def _mesh_option(p):
    p.add_argument("-n", type=int, default=150, metavar="N",
                   help=f"plant mesh intervals, {MIN_MESH_INTERVALS}..{MAX_MESH_INTERVALS} "
                        "(default 150: h = 1/300 m for L = 0.5 m)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="flatbeam", description=__doc__, formatter_class=_FORMATTER)
    parser.add_argument("--version", action="version", version=f"flatbeam {version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser,
                                help="one of the commands below; `flatbeam COMMAND --help` for its options")

    p = _sub(sub, "coefficients", "generating functions at x = L and the series coefficients",
             ["flatbeam coefficients -N 20 --digits 30", "flatbeam coefficients --config beam.toml --json",
              "flatbeam coefficients --latex 2"])
    p.add_argument("--config", metavar="FILE", help="TOML file with a [beam] table (default: the paper's experiment)")
    p.add_argument("-N", type=int, default=20, help="highest k, 0..200 (default 20)")
    p.add_argument("--digits", type=int, default=30, help="significant digits, 1..1000 (default 30)")
    p.add_argument("--json", action="store_true", help="one JSON object instead of a table (with --latex too)")
    p.add_argument("--latex", type=int, metavar="K", help="print g_K and h_K in LaTeX (0 <= K <= N)")
    p.set_defaults(func=cmd_coefficients)

    p = _sub(sub, "plan", "plan a transfer: cart trajectory f, its derivatives and the tip",
             ["flatbeam plan --problem 2 --csv plan.csv", "flatbeam plan --config transfer.toml --plot plan.png"])
    _source(p)
    p.add_argument("--dt", type=float, default=None, help=f"output time step in s (default {DEFAULT_DT})")
    p.add_argument("--csv", metavar="FILE", help="write t,f,f_dot,f_ddot,tip to this CSV file (its folder must exist)")
    p.add_argument("--plot", metavar="FILE", help="draw f, its first three derivatives and the planned tip to this PNG")
    p.set_defaults(func=cmd_plan)
    from flatbeam.integration import plan_limits  # limits, --fastest, robustness

    plan_limits.add_plan_options(p)

    p = _sub(sub, "export", "export the planner or plant as FMU, the plant as Modelica, or both coupled as SSP",
             ["flatbeam export planner-fmu planner.fmu --problem 2", "flatbeam export plant-fmu plant.fmu -n 150",
              "flatbeam export system system.ssp", "flatbeam export modelica beam.mo"])
    kinds = p.add_subparsers(dest="what", required=True, metavar="KIND", parser_class=_Parser,
                             help="what to export; `flatbeam export KIND --help` for its options")

    q = _sub(kinds, "planner-fmu", "the planner as a self-contained C FMU (outputs f, f_dot, f_ddot, tip, tip_slope)",
             ["flatbeam export planner-fmu planner.fmu --problem 1 --fmi 3",
              "flatbeam export planner-fmu planner.fmu --config transfer.toml"])
    q.add_argument("out", metavar="OUT.fmu", help="the FMU file to write (its folder must exist)")
    _source(q)
    q.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version (default 2: CS + ME)")
    _platform_options(q)
    from flatbeam.integration import export_planner

    export_planner.add_options(q)
    q.set_defaults(func=cmd_export_planner)

    q = _sub(kinds, "plant-fmu", "the finite-difference plant as a self-contained C FMU (input f, FMI CS)",
             ["flatbeam export plant-fmu plant.fmu", "flatbeam export plant-fmu plant.fmu --config beam.toml -n 300"])
    q.add_argument("out", metavar="OUT.fmu", help="the FMU file to write (its folder must exist)")
    _source(q, problem=False, transfer=False)
    _mesh_option(q)
    q.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version (default 2)")
    q.add_argument("--model-exchange", choices=("physical", "modal"), default=None,
                   help="modal (the default for --fmi 2): the plant truncated to its lowest modes, whose Model "
                        "Exchange integrators such as CVode run at their default settings; physical (the default "
                        "for --fmi 3, Co-Simulation only): the paper's plant, all N + 1 coordinates")
    q.add_argument("--me-modes", type=int, default=None, metavar="M",
                   help="modes of the modal plant (default 8: tip error 2.5e-15 m on Problem 2, see the README)")
    _platform_options(q)
    q.set_defaults(func=cmd_export_plant)

    q = _sub(kinds, "modelica", "the finite-difference plant as a Modelica package (.mo)",
             ["flatbeam export modelica beam.mo", "flatbeam export modelica beam.mo --config beam.toml -n 60"])
    q.add_argument("out", metavar="OUT.mo", help="the Modelica file to write (its folder must exist)")
    _source(q, problem=False)  # the beam, and the transfer of FlatBeamMSL.Examples.PlannedMove
    _mesh_option(q)
    q.set_defaults(func=cmd_export_modelica)

    q = _sub(kinds, "system", "planner and plant FMUs coupled in an SSP archive (.ssp)",
             ["flatbeam export system system.ssp --problem 2",
              "flatbeam export system system.ssp --config t.toml -n 60"])
    q.add_argument("out", metavar="OUT.ssp", help="the SSP archive to write (its folder must exist)")
    _source(q)
    _mesh_option(q)
    q.add_argument("--fmi", type=int, choices=(2,), default=2,
                   help="FMI version of both FMUs: 2 only (integration/ssp.py writes FMI 2 connector types)")
    q.add_argument("--model-exchange", choices=("physical", "modal"), default="physical",
                   help="modal: the modal plant and the planner in Model Exchange, in a nested system run by "
                        "OMSimulator's CVode at the plant's tolerance (default physical: Co-Simulation)")
    _platform_options(q)
    export_planner.add_options(q)
    q.set_defaults(func=cmd_export_system)
    plan_limits.add_robustness_command(sub)

    p = _sub(sub, "regression", "co-simulate both problems from fresh FMUs against the stored references",
             ["flatbeam regression", "flatbeam regression --update"])
    p.add_argument("--update", action="store_true", help="rewrite the references, reporting what changed")
    p.set_defaults(func=cmd_regression)

    p = _sub(sub, "reproduce", "the paper's problems end to end (plans, FMUs, co-simulation, figures)",
             ["flatbeam reproduce --out out", "flatbeam reproduce --config transfer.toml --out run1"])
    p.add_argument("--config", metavar="FILE", help="TOML file with [beam] (and [transfer]) tables")
    p.add_argument("--out", default="out", metavar="DIR",
                   help="output folder, created if missing; its parent must exist (default ./out)")
    p.add_argument("--no-compare", action="store_true",
                   help="skip the comparison with Ruckig and input shapers (about 20 s; needs flatbeam[compare])")
    p.add_argument("--platforms", default="host", metavar="LIST",
                   help="binaries of the FMUs it builds and runs: host (default: this machine), all, or a comma list "
                        "as for export (every platform costs a first run minutes of compiling)")
    p.set_defaults(func=cmd_reproduce)

    from flatbeam.integration.sweep import add_parser as add_sweep_parser  # flatbeam sweep

    add_sweep_parser(sub)
    from flatbeam.integration import calibrate, modes  # issue 25: flatbeam modes, flatbeam calibrate

    modes.add_parser(sub)
    calibrate.add_parser(sub)
    return parser


def _one_line(exc: BaseException) -> str:
    text = str(exc)
    output = getattr(exc, "compiler_output", "")
    if output:  # a failed build: its first line and the compiler's last word, not the whole log
        text = text.splitlines()[0] + " " + output.strip().splitlines()[-1]
    problems = getattr(exc, "problems", None)
    if problems:
        text = text.splitlines()[0] + " " + "; ".join(problems[:3])
    text = " ".join(text.split()) or type(exc).__name__
    return text if len(text) <= 600 else text[:580] + " ..."


def _check_paths(args) -> None:
    """Every output path of the command differs from its inputs and from its other outputs."""
    outputs = {flag: getattr(args, attr, None) for attr, flag in OUTPUT_OPTIONS.items()}
    if args.command in ("reproduce", "sweep", "calibrate"):  # their output is the option --out, not OUT
        outputs["--out"] = outputs.pop("OUT")
    inputs = {flag: getattr(args, attr, None) for attr, flag in INPUT_OPTIONS.items()}
    distinct_outputs(outputs, inputs)


def _run(args, name: str) -> int:
    settings.debug()  # a bad FLATBEAM_DEBUG is refused now, not while an internal error is shown
    progress = Progress(name, after=settings.progress_after())
    ok = False
    try:
        _check_paths(args)
        with warnings.catch_warnings():
            warnings.filterwarnings("error", message=FLOAT_WARNINGS, category=RuntimeWarning)
            # commands registered by other modules (robustness, sweep) take (args) only
            takes_progress = len(inspect.signature(args.func).parameters) >= 2
            code = args.func(args, progress) if takes_progress else args.func(args)
        ok = True
        return code
    finally:
        progress.close(ok)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.config_once = config.once(getattr(args, "config", None))  # --config is read once, when first needed
    name = args.command + (f" {args.what}" if getattr(args, "what", None) else "")
    try:
        return _run(args, name)
    except FlatbeamError as exc:  # every error flatbeam raises on purpose: one line, exit 2
        print(f"flatbeam {name}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_INPUT
    except OSError as exc:  # a file that cannot be read or written
        where = f" {exc.filename!r}" if getattr(exc, "filename", None) else ""
        print(f"flatbeam {name}: error: cannot access{where}: {exc.strerror or _one_line(exc)}", file=sys.stderr)
        return EXIT_INPUT
    except RuntimeWarning as exc:  # FLOAT_WARNINGS: a value beyond float64 that no check caught
        print(f"flatbeam {name}: error: a float64 computation overflowed ({exc}): an input is too large or "
              "too small for this computation; nothing was written", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print(f"flatbeam {name}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # a bug: still one line, unless asked for the traceback
        if settings.debug():
            raise
        print(f"flatbeam {name}: internal error: {type(exc).__name__}: {_one_line(exc)} "
              "(FLATBEAM_DEBUG=1 shows the traceback; please report it)", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
