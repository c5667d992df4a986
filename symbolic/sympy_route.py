"""Closed forms by plain ``sympy.integrate`` for profiles outside the exact family.

For EI not of the form c (1 + beta x)^p, sympy can usually do g_1, h_1 and
sometimes a few more before the integrals grow out of reach (or it hangs). This
route runs only when asked for (``method="sympy"``, or LaTeX of a k outside the
exact family), never to decide silently which k a normal run takes from where:
the integrations run in a forked child that streams each finished k back, and a
k that does not finish within the timeout makes the caller raise an error.
"""

from __future__ import annotations

import multiprocessing as mp
import time

import sympy as sp

from .beam import Beam, x


def nested_integrals(beam: Beam, k: int, previous: sp.Expr, tip: sp.Expr) -> sp.Expr:
    """-int int (1/EI) int int rho*previous + tip, all integrals from 0 (paper eqs. g1sol, gksol)."""
    inner = sp.integrate(sp.integrate(beam.rho.expr * previous, (x, 0, x)), (x, 0, x))
    return -sp.integrate(sp.integrate(inner / beam.EI.expr, (x, 0, x)), (x, 0, x)) + tip


def _first_tips(beam: Beam) -> tuple[sp.Expr, sp.Expr]:
    """The tip-mass terms of g_1 and h_1: -m int int x/EI and J int int 1/EI."""
    g_tip = -beam.m * sp.integrate(sp.integrate(x / beam.EI.expr, (x, 0, x)), (x, 0, x))
    h_tip = beam.J * sp.integrate(sp.integrate(1 / beam.EI.expr, (x, 0, x)), (x, 0, x))
    return g_tip, h_tip


def _worker(beam: Beam, N: int, conn) -> None:
    g, h = sp.Integer(1), x
    g_tip, h_tip = _first_tips(beam)
    for k in range(1, N + 1):
        g = nested_integrals(beam, k, g, g_tip if k == 1 else 0)
        h = nested_integrals(beam, k, h, h_tip if k == 1 else 0)
        if g.has(sp.Integral) or h.has(sp.Integral):
            break
        conn.send((k, g, h))
    conn.close()


def sympy_closed_forms(beam: Beam, N: int, budget: float = 5.0) -> list[tuple[sp.Expr, sp.Expr]]:
    """[(g_k, h_k) for k = 1..K], K <= N being as many as sympy finishes within ``budget`` seconds."""
    if beam.is_segmented or beam.rho.expr is None or beam.EI.expr is None or N < 1 or budget <= 0:
        return []
    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_worker, args=(beam, N, child), daemon=True)
    proc.start()
    child.close()
    results = []
    deadline = time.monotonic() + budget
    try:
        while len(results) < N:
            remaining = deadline - time.monotonic()
            if remaining <= 0 or not parent.poll(remaining):
                break
            try:
                k, g, h = parent.recv()
            except EOFError:
                break
            results.append((g, h))
    finally:
        if proc.is_alive():
            proc.terminate()
        proc.join()
        parent.close()
    return results


def ode_residual(beam: Beam, k: int, f: sp.Expr, previous: sp.Expr, points, dps: int = 40) -> float:
    """Largest |(EI f'')'' + rho f_{k-1}| at the points, relative to |rho f_{k-1}| (numeric, dps digits)."""
    lhs = sp.diff(beam.EI.expr * sp.diff(f, x, 2), x, 2)
    src = beam.rho.expr * previous
    worst = 0.0
    for p in points:
        a = sp.N((lhs + src).subs(x, p), dps)
        b = sp.N(src.subs(x, p), dps)
        worst = max(worst, abs(float(a / b)) if b != 0 else abs(float(a)))
    return worst
