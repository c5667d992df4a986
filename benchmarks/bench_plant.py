"""Benchmark: the exact modal reference simulation against scipy's Radau on the same finite-difference model.

Default mesh (150 intervals, h = 1/300), 3 s of a degree-7 smoothstep cart move
0.4 m -> 0 m, output every 1 ms. The truth is the modal simulation at 1/8 ms;
each run is scored by its largest tip error on the 1 ms grid.

Radau integrates the same equations M u'' + K u = (b2 - M r) f'' in cart-frame
coordinates u = q - r f with the constant sparse Jacobian of the first-order
system (in ground-frame q the cancellation in K q makes it crawl: ~90 s at
rtol 1e-6). It is run down a ladder of tolerances until the error stops
improving: below about rtol 1e-6 its step size collapses (the Newton updates
drown in the rounding noise of the stiff linear solves), so it cannot reach
the modal accuracy at all. The ratio compares the modal run (model setup and
modal decomposition included) with the fastest Radau run within a factor 2 of
the best Radau accuracy.

Run: python benchmarks/bench_plant.py  (about half a minute)
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small dense matrices: threads only add noise on a shared machine

import numpy as np  # noqa: E402
from _baselines import radau_cart_frame  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
from _timing import timed  # noqa: E402

from flatbeam.plant import FiniteDifferenceBeam, simulate  # noqa: E402
from flatbeam.plant.inputs import smoothstep_cart  # noqa: E402
from flatbeam.symbolic.beam import Beam  # noqa: E402

T_END, DT = 3.0, 1e-3


def modal_run(beam, cart):
    return simulate(FiniteDifferenceBeam(beam), cart, T_END, DT)  # a fresh model: setup is timed too


def radau_run(model, cart, t_eval, rtol):
    sol = radau_cart_frame(model, lambda t: cart(t)[2], T_END, t_eval, rtol, rtol * 1e-3)
    f = cart(sol.t)[0]
    return model.outputs["tip"](sol.y[:model.n].T + np.outer(f, model.r), f), sol


def main():
    beam = Beam.experiment()
    cart = smoothstep_cart(0.4, 0.0, T_END)
    model = FiniteDifferenceBeam(beam)
    truth = simulate(model, cart, T_END, DT / 8)
    t_eval, tip_truth = truth.t[::8], truth.tip[::8]
    deflection = np.abs(tip_truth - truth.f[::8]).max()

    modal_time, modal = timed(lambda: modal_run(beam, cart), repeat=5)
    modal_error = np.abs(modal.tip - tip_truth).max()
    print(f"model: finite differences, {model.n_intervals} intervals, {model.n} coordinates, "
          f"highest frequency {model.modes[0][-1]:.3g} rad/s")
    print(f"input: smoothstep 0.4 m -> 0 m in {T_END:g} s, output every {DT * 1e3:g} ms; "
          f"largest tip deflection from the cart {deflection:.3e} m")
    print(f"modal reference  : {modal_time * 1e3:9.1f} ms  tip error {modal_error:.2e} m")

    runs = []
    for rtol in (1e-4, 1e-5, 1e-6, 1e-7):
        radau_time, (tip, sol) = timed(lambda: radau_run(model, cart, t_eval, rtol), repeat=1)
        error = np.abs(tip - tip_truth).max()
        print(f"Radau rtol {rtol:.0e}: {radau_time * 1e3:9.1f} ms  tip error {error:.2e} m  "
              f"({sol.nfev} f-evals, {sol.nlu} LU)")
        runs.append((radau_time, error, rtol))
        if error <= modal_error or (len(runs) > 1 and error > 0.5 * runs[-2][1]):
            break
    best_error = min(error for _, error, _ in runs)
    radau_time, error, rtol = min(run for run in runs if run[1] <= 2 * best_error)
    print(f"ratio Radau (rtol {rtol:.0e}, tip error {error:.1e} m) / modal (tip error {modal_error:.1e} m): "
          f"{radau_time / modal_time:.0f}")


if __name__ == "__main__":
    main()
