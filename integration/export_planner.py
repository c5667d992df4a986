"""Command-line glue of ``export planner-fmu``: the planning options of ``flatbeam plan`` (``--fastest``,
``--family``, the config's [limits], [robust], [cart]) and the motion block's ladder.

cli.py calls :func:`add_options` on the parser and :func:`export` as the command. A plan that violates one of
the config's limits is refused like ``plan`` refuses it: the feasibility table, exit status 3, nothing written.
"""

from __future__ import annotations

from flatbeam.common.errors import PlanError

from . import plan_limits

FAMILIES = plan_limits.FAMILIES


def add_options(q, families=FAMILIES) -> None:
    """--fastest, --s-range, --write-transfer and --family, as on ``plan`` (``export system``: the Gevrey step
    only, until integration/system.py builds its planner FMU with the motion block that carries a shaped plan)."""
    plan_limits.add_plan_options(q, families)


def plan_of(args, beam, transfer):
    """(plan, limits, robust) of the export: the --fastest plan, or the config's transfer."""
    from flatbeam.fmu_planner.planner import make_plan

    limits, robust = plan_limits.config_tables(args)
    if robust is not None and not args.fastest:
        raise PlanError("[robust]: a robust plan is searched by --fastest; add --fastest")
    if args.fastest:
        return plan_limits.fastest_plan(args, beam, transfer, args.family, limits, robust), limits, robust
    return make_plan(beam, transfer), limits, robust


def _violated(plan, limits) -> bool:
    """Print the feasibility table of a plan that violates a limit (as ``plan`` does); True if it does."""
    from flatbeam.fmu_planner.limits import check, format_table

    if not limits:
        return False
    report = check(plan, limits)
    if report.ok:
        return False
    print("limits:")
    print(format_table(report))
    print(f"refused: the plan violates {', '.join(report.violated)}; nothing written")
    return True


def system_plan(args, beam, transfer):
    """(plan, status) of ``export system``: the Gevrey plan of the transfer or of --fastest; status 3 if it
    violates one of the config's limits ([robust] is refused: its plans are shaped)."""
    limits, robust = plan_limits.config_tables(args)
    if robust is not None:
        raise PlanError("[robust]: export system carries Gevrey-step plans; export the planner with "
                        "`export planner-fmu --fastest`")
    plan, _, _ = plan_of(args, beam, transfer)
    return plan, (plan_limits.VIOLATED if _violated(plan, limits) else 0)


def export(args, beam, transfer, out, progress, after=None) -> int:
    """The planner FMU of the plan (the motion block with [limits]) at ``out``; 3 if the plan violates a limit.
    ``after(staged_path)`` runs on the built FMU before it replaces ``out`` (the cross-check): if it fails,
    an existing ``out`` stays as it was."""
    from flatbeam.common.files import staged
    from flatbeam.fmu_planner.fmu.export import build_planner_fmu, motion_ladder

    progress("plan (limits, --fastest)")
    plan, limits, robust = plan_of(args, beam, transfer)
    if _violated(plan, limits):
        progress.close()
        return plan_limits.VIOLATED
    progress("the motion block's designs")
    ladder = motion_ladder(beam, plan.transfer, limits, robust)
    progress(f"build the planner FMU (FMI {args.fmi})")
    with staged(out, "OUT") as part:
        build_planner_fmu(plan, part, args.fmi, platforms=args.platforms, ladder=ladder)
        if after is not None:
            after(part)
    progress.close()
    print(f"wrote {out} (planner, FMI {args.fmi}, validated with fmpy"
          f"{f', motion block: {len(ladder.designs)} designs' if ladder else ''})")
    return 0
