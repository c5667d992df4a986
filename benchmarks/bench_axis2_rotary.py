"""Plant FMU: the cost of an attached rotary inertia's slope coordinate (issue 25), CPU time of the mode computation.

With an attached J the stiffness factor is no longer a band: the plant FMU takes the dense Jacobi SVD, O(N^3),
instead of the band SVD, O(N^2). One FMU (a stepped beam, one attachment with m and J at x = 0.1 m) is
initialized (fmi2ExitInitializationMode computes the modes) with attachment_J[1] = J (the dense path) and
attachment_J[1] = 0 (the band path), in the same run; printed: the CPU seconds per initialization and the ratio.

    python benchmarks/bench_axis2_rotary.py [--n 150] [--repeats 3]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=150)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()

    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from flatbeam.plant import FiniteDifferenceBeam
    from flatbeam.plant.fmu import build_plant_fmu
    from flatbeam.symbolic.beam import Beam

    beam = Beam.from_mapping({"m": 0.402, "J": 1.9e-4,
                              "segment": [{"end": 0.25, "rho": "0.11", "EI": "0.297"},
                                          {"end": 0.5, "rho": "0.22", "EI": "0.6"}],
                              "mass": [{"at": 0.1, "m": 0.05, "J": 1e-5}]})
    with tempfile.TemporaryDirectory() as tmp:
        fmu = build_plant_fmu(FiniteDifferenceBeam(beam, args.n), Path(tmp) / "plant.fmu", 2, platforms="host")
        md = read_model_description(fmu)
        vr = {v.name: v.valueReference for v in md.modelVariables}
        folder = extract(fmu, Path(tmp) / "unzipped")

        def initialize(J: float) -> float:
            s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier)
            s.instantiate()
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
            s.setReal([vr["attachment_J[1]"]], [J])
            start = time.process_time()
            s.exitInitializationMode()
            cpu = time.process_time() - start
            s.terminate()
            s.freeInstance()
            return cpu

        dense = min(initialize(1e-5) for _ in range(args.repeats))
        band = min(initialize(0.0) for _ in range(args.repeats))
    print(f"N = {FiniteDifferenceBeam(beam, args.n).n_intervals}: modes with an attached J (dense Jacobi SVD) "
          f"{dense:.4f} CPU-s, without (band SVD) {band:.4f} CPU-s, ratio {dense / band:.1f}")
    print(f"load: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
