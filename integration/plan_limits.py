"""Command-line glue for limits, ``--fastest``, robust plans and ``flatbeam robustness``.

cli.py registers these in one block each: ``add_plan_options`` on ``plan`` (and
``add_fastest_options`` on ``export``), ``prepare`` before the plan is made, ``report`` after it,
and ``add_robustness_command`` for the subcommand. Exit status 3 means a limit is violated.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

from flatbeam.common.errors import EXIT_CHECK_FAILED

VIOLATED = EXIT_CHECK_FAILED  # the exit status of a violated limit


def add_fastest_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--fastest", action="store_true",
                   help="shortest T (and best s) within the config's [limits]; see --family")
    p.add_argument("--s-range", type=float, nargs=2, metavar=("MIN", "MAX"), default=(1.05, 1.95),
                   help="Gevrey orders s searched by --fastest (default 1.05 1.95)")
    p.add_argument("--write-transfer", metavar="FILE", help="write the --fastest [transfer] table to FILE (TOML)")


#: The flat-output families of --fastest; "fastest" is the shorter plan of the other two
FAMILIES = ("fastest", "gevrey", "shaped")


def add_plan_options(p: argparse.ArgumentParser, families=FAMILIES) -> None:
    add_fastest_options(p)
    if len(families) > 1:
        p.add_argument("--family", choices=families, default=families[0],
                       help="flat output for --fastest: the shorter plan of the two families (default), the Gevrey "
                            "step, or an optimised superposition of short Gevrey steps (shaped; always with [robust])")
    else:
        p.set_defaults(family=families[0])


def config_tables(args):
    """The [limits] and [robust] tables of ``--config`` (None, None without one)."""
    from flatbeam.integration.config import of_args

    found = of_args(args)  # the one read of --config
    return (found.limits, found.robust) if found is not None else (None, None)


def fastest_from_args(args, beam, transfer, family, limits, robust):
    """--fastest: fmu_planner.fastest.fastest_plan of the family (--write-transfer: the Gevrey step, the only
    family a [transfer] table describes), each family's result printed."""
    from flatbeam.common.errors import PlanError
    from flatbeam.fmu_planner.fastest import fastest_plan, write_transfer

    if not limits:
        raise PlanError("--fastest needs a [limits] table in the --config file")
    if args.write_transfer and (family == "shaped" or robust is not None):
        raise PlanError("--write-transfer: a shaped plan is not described by a [transfer] table; use --family gevrey")
    found = fastest_plan(beam, transfer, limits, "gevrey" if args.write_transfer else family, robust,
                         s_range=tuple(args.s_range))
    if "gevrey" in found.results:
        res = found.results["gevrey"]
        print(f"fastest (Gevrey step): T = {res.T:.4f} s, s = {res.s:.4f}, N = {res.N}, "
              f"active: {', '.join(res.active) or 'none'} ({res.evaluations} plans tried)")
        if args.write_transfer:
            path = write_transfer(args.write_transfer, replace(transfer, N="auto"), res)
            print(f"  wrote {path}")
    if "shaped" in found.results:
        _print_shaped(found.results["shaped"])
    if "shaped" in found.failures and family == "fastest" and not args.write_transfer:
        print(f"  (no shaped plan: {found.failures['shaped']})")
    if len(found.results) > 1:
        print(f"  chosen: the {'shaped' if found.family == 'shaped' else 'Gevrey'} plan, T = {found.T:.4f} s")
    return found.plan


def _print_shaped(res) -> None:
    """What a shaped plan claims: its design, T, the active limits; robust: the zeros or the residual claim."""
    print(f"fastest ({res.plan.describe()}): T = {res.T:.4f} s, s = {res.plan.s:g}, N = {res.plan.N}, "
          f"active: {', '.join(res.active) or ('the spectrum zeros' if res.zeros is not None else 'none')}")
    if res.zeros is not None:
        print(f"  robust: flat-output spectrum zero at omega = {', '.join(f'{w:.5g}' for w in res.zeros)} rad/s")
    if res.residual is not None:
        print(_residual_line(res.residual))


def _residual_line(claim) -> str:
    worst = ", ".join(f"{k} x{v:.3g}" for k, v in claim.worst_sample.items())
    return (f"  robust: residual <= {claim.tolerance:.3g} m over the box ({len(claim.samples)} samples, spectrum "
            f"formula): worst {claim.worst:.3g} m at {worst}; modes with rows: "
            f"{', '.join(str(k + 1) for k in claim.modes)}")


def prepare(args, beam, transfer):
    """(transfer, plan or None): with --fastest the plan is searched here."""
    limits, robust = config_tables(args)
    if not getattr(args, "fastest", False):
        if getattr(args, "write_transfer", None):
            from flatbeam.common.errors import PlanError

            raise PlanError("--write-transfer needs --fastest")
        return transfer, None
    plan = fastest_from_args(args, beam, transfer, args.family, limits, robust)
    return plan.transfer, plan


def report(args, plan) -> int:
    """Peaks of f..f''' always; the feasibility table when the config has [limits]. 3 if violated."""
    from flatbeam.fmu_planner.limits import check, format_peaks, format_table, signal_peaks

    limits, _ = config_tables(args)
    print("continuous peaks over [0, T]:")
    print(format_peaks(signal_peaks(plan)))
    if not limits:
        return 0
    rep = check(plan, limits)
    print("limits:")
    print(format_table(rep))
    return 0 if rep.ok else VIOLATED


# -- flatbeam robustness ---------------------------------------------------------------------------

def add_robustness_command(sub) -> None:
    p = sub.add_parser("robustness", help="residual after T as the plant's parameters deviate from the plan's")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--problem", type=int, choices=(1, 2), help="the paper's Problem 1 or 2 (default 2)")
    src.add_argument("--config", help="TOML file with [beam], [transfer] (and [limits], [robust]) tables")
    add_plan_options(p)
    p.add_argument("--parameters", nargs="+", default=["m", "J", "EI", "rho", "L"],
                   choices=("m", "J", "EI", "rho", "L"), help="plant parameters varied (default all)")
    p.add_argument("--range", type=float, default=0.1, help="relative half-range (default 0.1: +-10 %%)")
    p.add_argument("--points", type=int, default=9, help="factors per parameter (default 9)")
    p.add_argument("--map", nargs=2, metavar=("P", "Q"), choices=("m", "J", "EI", "rho", "L"),
                   help="also a 2-D map of the residual over two parameters")
    p.add_argument("-n", type=int, default=50, help="Hermite FE plant elements (default 50)")
    p.add_argument("--plot", help="draw the curves (and the map) to this PNG")
    p.set_defaults(func=cmd_robustness)


def cmd_robustness(args) -> int:
    import numpy as np

    from flatbeam.common.errors import InputError
    from flatbeam.fmu_planner.planner import make_plan, problem
    from flatbeam.integration.comparison import robustness_figure, robustness_map, robustness_table
    from flatbeam.integration.config import of_args

    if not (0 < args.range < 0.9):
        raise InputError(f"--range = {args.range}: must lie in (0, 0.9)")
    if not (2 <= args.points <= 101):
        raise InputError(f"--points = {args.points}: must be a whole number in [2, 101]")
    beam, transfer = of_args(args).problem if args.config else problem(args.problem or 2)
    transfer, plan = prepare(args, beam, transfer)
    plan = plan or make_plan(beam, transfer)
    factors = np.linspace(1 - args.range, 1 + args.range, args.points)
    print(f"plan: T = {plan.T:.4f} s, N = {plan.N}; residual max|tip - end| after T on a Hermite FE plant "
          f"(n = {args.n}) with one parameter scaled:")
    table = robustness_table(plan, args.parameters, factors, args.n)
    head = f"  {'factor':<8}" + "".join(f"{p:>12}" for p in args.parameters)
    print(head)
    for k, f in enumerate(factors):
        print(f"  x {f:<6.3f}" + "".join(f"{table[p][k]:>12.2e}" for p in args.parameters))
    grid = None
    if args.map:
        P, Q = args.map
        grid = robustness_map(plan, P, Q, factors, factors, args.n)
        print(f"2-D map: residual [m], rows {P} factor, columns {Q} factor")
        print(f"  {'':<8}" + "".join(f"{q:>10.3f}" for q in factors))
        for i, f in enumerate(factors):
            print(f"  {f:<8.3f}" + "".join(f"{v:>10.1e}" for v in grid[i]))
    _, robust = config_tables(args)
    if robust is not None and robust.tolerance is not None:
        _box_check(plan, robust, args.n)
    if args.plot:
        robustness_figure(args.plot, factors, table, (args.map, factors, grid) if args.map else None)
        print(f"  wrote {args.plot}")
    return 0


def _box_check(plan, robust, n: int) -> None:
    """The [robust] tolerance on the FE plant at every sample of the design's check grid (joint box)."""
    import numpy as np

    from flatbeam.fmu_planner.robust import perturbed
    from flatbeam.integration.comparison import plan_residuals
    from flatbeam.plant import HermiteBeam

    samples = robust.samples(2 * robust.grid - 1)
    fe = np.array(plan_residuals(plan, [HermiteBeam(perturbed(plan.beam, **s), n) for s in samples]))
    worst = samples[int(np.argmax(fe))]
    verdict = "holds" if fe.max() <= robust.tolerance else "EXCEEDED"
    print(f"joint box ({len(samples)} samples, every parameter in its [robust] range at once): worst residual "
          f"{fe.max():.3g} m at {', '.join(f'{k} x{v:.3g}' for k, v in worst.items())}; tolerance "
          f"{robust.tolerance:.3g} m {verdict}")
