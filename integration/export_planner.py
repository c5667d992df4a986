"""Command-line glue of ``export planner-fmu``: the planning options of ``flatbeam plan`` (``--fastest``,
``--family``, the config's [limits], [robust], [cart]) and the motion block's ladder (issue 23).

cli.py calls :func:`add_options` on the parser and :func:`export` as the command. A plan that violates one of
the config's limits is refused like ``plan`` refuses it: the feasibility table, exit status 3, nothing written.
"""

from __future__ import annotations

from flatbeam.common.errors import PlanError

from . import plan_limits

FAMILIES = ("fastest", "gevrey", "shaped")


def add_options(q) -> None:
    plan_limits.add_fastest_options(q)
    q.add_argument("--family", choices=FAMILIES, default="fastest",
                   help="flat output for --fastest: the faster of the two (default), the Gevrey step, or the "
                        "shaped superposition of short Gevrey steps (always with [robust])")


def _fastest(args, beam, transfer, limits, robust):
    family = "shaped" if robust is not None else args.family
    if family != "fastest":
        return plan_limits._fastest(args, beam, transfer, family, limits, robust)
    found = []
    for name in ("shaped", "gevrey"):
        try:
            found.append(plan_limits._fastest(args, beam, transfer, name, limits, None))
        except PlanError:
            if name == "gevrey" and not found:
                raise
    return min(found, key=lambda p: p.T)


def plan_of(args, beam, transfer):
    """(plan, limits, robust) of the export: the --fastest plan, or the config's transfer."""
    from flatbeam.fmu_planner.planner import make_plan

    limits, robust = plan_limits._config_tables(args)
    if robust is not None and not args.fastest:
        raise PlanError("[robust]: a robust plan is searched by --fastest; add --fastest")
    if args.fastest:
        return _fastest(args, beam, transfer, limits, robust), limits, robust
    return make_plan(beam, transfer), limits, robust


def export(args, beam, transfer, out, progress) -> int:
    """The planner FMU of the plan (the motion block with [limits]); 3 if the plan violates a limit."""
    from flatbeam.fmu_planner.fmu.export import build_planner_fmu, motion_ladder
    from flatbeam.fmu_planner.limits import check, format_table

    progress("plan (limits, --fastest)")
    plan, limits, robust = plan_of(args, beam, transfer)
    if limits:
        report = check(plan, limits)
        if not report.ok:
            progress.close()
            print("limits:")
            print(format_table(report))
            print(f"refused: the plan violates {', '.join(report.violated)}; nothing written")
            return plan_limits.VIOLATED
    progress("the motion block's designs")
    ladder = motion_ladder(beam, plan.transfer, limits, robust)
    progress(f"build the planner FMU (FMI {args.fmi})")
    path = build_planner_fmu(plan, out, args.fmi, platforms=args.platforms, ladder=ladder)
    progress.close()
    print(f"wrote {path} (planner, FMI {args.fmi}, validated with fmpy"
          f"{f', motion block: {len(ladder.designs)} designs' if ladder else ''})")
    return 0
