"""The planner FMU, all in this folder: ``planner.c`` and ``gevrey.[ch]`` are its model
code (written against ``fmukit/c/fmu_model.h``), ``export.py`` declares its variable
table, generates the plan header and builds it with :func:`fmukit.build_fmu`. ``tests/c/planner_probe.c``
runs the model code without the FMI layer, for the tests and benchmarks.
Copy the folder's pattern (or ``plant/fmu``) to make a new FMU.
"""
from .export import OUTPUTS, build_planner_fmu, export_planner_fmu, planner_table

__all__ = ["OUTPUTS", "build_planner_fmu", "export_planner_fmu", "planner_table"]
