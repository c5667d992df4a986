"""Command-line glue of ``export planner-fmu`` and ``export system``: the planning options of ``flatbeam plan``
(``--fastest``, ``--family``, the config's [limits], [robust], [cart], [[moves]]) and the motion block's ladder.

cli.py calls :func:`add_options` on the parser and :func:`export` as the command. A plan that violates one of
the config's limits is refused like ``plan`` refuses it: the feasibility table, exit status 3, nothing written.
"""

from __future__ import annotations

from flatbeam.common.errors import PlanError

from . import plan_limits

FAMILIES = plan_limits.FAMILIES


def add_options(q, families=FAMILIES) -> None:
    """--fastest, --s-range, --write-transfer and --family, as on ``plan`` (``export planner-fmu`` and ``export
    system`` alike)."""
    plan_limits.add_plan_options(q, families)


def plan_of(args, beam, transfer):
    """(plan, limits, robust) of the export: the --fastest plan, or the config's transfer."""
    from flatbeam.fmu_planner.planner import make_plan

    limits, robust = plan_limits.config_tables(args)
    if robust is not None and not args.fastest:
        raise PlanError("[robust]: a robust plan is searched by --fastest; add --fastest")
    if args.fastest:
        return plan_limits.fastest_from_args(args, beam, transfer, args.family, limits, robust), limits, robust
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
    """(plan, status, motion) of ``export system``: the plan of ``plan`` (the transfer's, or --fastest's with
    --family and [robust]), status 3 if it violates one of the config's limits, and the keyword arguments of
    its planner FMU's motion block (``ladder``, ``schedule``: integration.system.build_system)."""
    from flatbeam.fmu_planner.fmu.export import motion_ladder

    schedule = _schedule(args)
    plan, limits, robust = plan_of(args, beam, transfer)
    if _violated(plan, limits):
        return plan, plan_limits.VIOLATED, {}
    return plan, 0, {"ladder": motion_ladder(beam, plan.transfer, limits, robust), "schedule": schedule}


def _schedule(args):
    """The config's [[moves]] (Config.moves), checked before any planning: they need the motion block, i.e. a
    motion limit in [limits]."""
    from flatbeam.fmu_planner.moves import kinematic
    from flatbeam.integration.config import of_args

    config = of_args(args)
    if config is None:
        return ()
    schedule = config.moves
    limits, _ = plan_limits.config_tables(args)
    if schedule and (limits is None or not kinematic(limits)):
        raise PlanError("[[moves]]: a schedule of moves needs the motion block: add a [limits] table with a motion "
                        "limit (velocity, acceleration, jerk, ...)")
    return schedule


def export(args, beam, transfer, out, progress, after=None) -> int:
    """The planner FMU of the plan (the motion block with [limits]) at ``out``; 3 if the plan violates a limit.
    ``after(staged_path)`` runs on the built FMU before it replaces ``out`` (the cross-check): if it fails,
    an existing ``out`` stays as it was."""
    from flatbeam.common.files import staged
    from flatbeam.fmu_planner.fmu.export import build_planner_fmu, motion_ladder

    schedule = _schedule(args)  # a bad [[moves]] fails before the planning
    progress("plan (limits, --fastest)")
    plan, limits, robust = plan_of(args, beam, transfer)
    if _violated(plan, limits):
        progress.close()
        return plan_limits.VIOLATED
    progress("the motion block's designs")
    ladder = motion_ladder(beam, plan.transfer, limits, robust)
    progress(f"build the planner FMU (FMI {args.fmi})")
    with staged(out, "OUT") as part:
        build_planner_fmu(plan, part, args.fmi, platforms=args.platforms, ladder=ladder, schedule=schedule)
        if after is not None:
            after(part)
    progress.close()
    print(f"wrote {out} (planner, FMI {args.fmi}, validated with fmpy"
          f"{f', motion block: {len(ladder.designs)} designs' if ladder else ''}"
          f"{f', {len(schedule)} scheduled moves' if schedule else ''})")
    return 0
