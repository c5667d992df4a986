"""flatbeam: flatness-based motion planning for a non-uniform moving cantilever beam with a tip mass.

The repository's top-level folders install as the subpackages of this one namespace
(``flatbeam.symbolic``, ``flatbeam.fmu_planner``, ``flatbeam.plant``, ``flatbeam.integration``, and
below them ``flatbeam.fmukit`` and ``flatbeam.common``). The names here are the public API; each is
imported when first used, so ``import flatbeam`` itself is cheap::

    import flatbeam
    beam, transfer = flatbeam.problem(2)
    plan = flatbeam.make_plan(beam, transfer)
    flatbeam.export_planner_fmu("planner.fmu", beam, transfer)
"""
from __future__ import annotations

from importlib import import_module

#: public name -> the module that defines it
_PUBLIC = {
    # errors
    "FlatbeamError": "flatbeam.common.errors",
    "InputError": "flatbeam.common.errors",
    # the beam and its generating functions
    "Beam": "flatbeam.symbolic.beam",
    "Segment": "flatbeam.symbolic.beam",
    "Attachment": "flatbeam.symbolic.beam",
    "generating_functions": "flatbeam.symbolic.generating",
    "series_coefficients": "flatbeam.symbolic.generating",
    # plans
    "Transfer": "flatbeam.fmu_planner.planner",
    "MotionPlan": "flatbeam.fmu_planner.planner",
    "make_plan": "flatbeam.fmu_planner.planner",
    "problem": "flatbeam.fmu_planner.planner",
    "load_config": "flatbeam.integration.config",
    "read_config": "flatbeam.integration.config",
    "Config": "flatbeam.integration.config",
    "Limits": "flatbeam.fmu_planner.limits",
    "check": "flatbeam.fmu_planner.limits",
    "fastest": "flatbeam.fmu_planner.fastest",
    "fastest_plan": "flatbeam.fmu_planner.fastest",
    "shaped_fastest": "flatbeam.fmu_planner.shaped",
    "Robust": "flatbeam.fmu_planner.robust",
    # plant models and their reference simulation
    "FiniteDifferenceBeam": "flatbeam.plant.fd",
    "HermiteBeam": "flatbeam.plant.fe",
    "simulate": "flatbeam.plant.simulate",
    # exports
    "export_planner_fmu": "flatbeam.fmu_planner.fmu.export",
    "export_plant_fmu": "flatbeam.plant.fmu.export",
    "export_modelica": "flatbeam.plant.modelica",
    "export_system": "flatbeam.integration.ssp",
    # co-simulation and studies
    "cosimulate": "flatbeam.integration.cosim",
    "Coupling": "flatbeam.integration.cosim",
    "run_study": "flatbeam.integration.sweep",
    "load_study": "flatbeam.integration.sweep",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    if name not in _PUBLIC:
        raise AttributeError(f"module 'flatbeam' has no attribute {name!r}")
    value = getattr(import_module(_PUBLIC[name]), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
