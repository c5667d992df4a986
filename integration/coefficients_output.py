"""What ``flatbeam coefficients`` prints: the boundary values g_k(L), h_k(L), their slopes and the
series coefficients, as a table or one JSON object, each number to the digits asked for."""

from __future__ import annotations

import mpmath


def decimal(value, digits: int) -> str:
    """A decimal string with ``digits`` significant digits (scientific outside [1, 10))."""
    return mpmath.nstr(value, digits, strip_zeros=False, min_fixed=1, max_fixed=0)


def segment_lines(beam, gf) -> list[str]:
    """One line per segment of a segmented beam with the route of its generating functions, and one per
    attachment (nothing for a plain beam: its method per k says it)."""
    if not beam.is_segmented:
        return []
    lines = [f"segments from the tip ({len(beam.segments)}; route of the generating functions on each):"]
    for i, (seg, route) in enumerate(zip(beam.segments, gf.segment_routes), 1):
        lines.append(f"  {i:>3}  x in [{float(seg.start):g}, {float(seg.end):g}] m: rho(x) = {seg.rho}, "
                     f"EI(x) = {seg.EI}   {route}")
    lines += [f"  attachment at x = {float(a.at):g} m: m = {float(a.m):g} kg, J = {float(a.J):g} kg m^2"
              for a in beam.masses]
    return lines


def coefficients_json(beam, gf, co, digits: int) -> dict:
    """The JSON object of ``flatbeam coefficients --json``."""
    return {
        "beam": {"L": str(beam.L), "m": str(beam.m), "J": str(beam.J), "rho": str(beam.rho), "EI": str(beam.EI)},
        "N": gf.N, "digits": digits, "digits_guaranteed": gf.digits_guaranteed,
        "g_L": [decimal(v, digits) for v in gf.g_L],
        "dg_L": [decimal(v, digits) for v in gf.dg_L],
        "h_L": [decimal(v, digits) for v in gf.h_L],
        "dh_L": [decimal(v, digits) for v in gf.dh_L],
        "c": [decimal(v, digits) for v in co.input],
        "tip": [decimal(v, digits) for v in co.tip],
        "tip_slope": [decimal(v, digits) for v in co.tip_slope],
        "checks": gf.checks,
        "method": gf.methods,
        "segments": [{"start": str(s.start), "end": str(s.end), "rho": str(s.rho), "EI": str(s.EI), "route": route}
                     for s, route in zip(beam.segments, gf.segment_routes)],
        "masses": [{"at": str(a.at), "m": str(a.m), "J": str(a.J)} for a in beam.masses],
    }


def print_coefficients(beam, gf, co, digits: int) -> None:
    """The table of ``flatbeam coefficients``, with the checks that can fail."""
    d, w = digits, digits + 8
    print(f"beam: {beam.describe()}")
    for line in segment_lines(beam, gf):
        print(line)
    print(f"generating functions at x = L, {d} significant digits\n")
    print(f"{'k':>3}  {'method':<15}{'g_k(L)':>{w}}{'g_k′(L)':>{w}}{'h_k(L)':>{w}}{'h_k′(L)':>{w}}")
    for k in range(gf.N + 1):
        vals = "".join(f"{decimal(v[k], d):>{w}}" for v in (gf.g_L, gf.dg_L, gf.h_L, gf.dh_L))
        print(f"{k:>3}  {gf.methods[k]:<15}{vals}")
    print("\nseries f(t) = Σ c_l p^(2l)(t); tip w(0,t) and tip slope w_x(0,t) likewise\n")
    print(f"{'l':>3}  {'c_l (cart input)':>{w}}{'tip':>{w}}{'tip slope':>{w}}")
    for l in range(gf.N + 1):
        vals = "".join(f"{decimal(v[l], d):>{w}}" for v in (co.input, co.tip, co.tip_slope))
        print(f"{l:>3}  {vals}")
    if gf.digits_guaranteed < d:
        print(f"\nonly {gf.digits_guaranteed} digits of the boundary values are guaranteed (float64 profile callable)")
    print("\nchecks (each can fail; see symbolic.generating.CHECKS):")
    for name, value in gf.checks.items():
        print(f"  {name}: {'not available (callable profile)' if value is None else f'{value:.2e}'}")
