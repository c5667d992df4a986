"""fmukit: the FMU packaging toolkit under both FMUs of this project.

It knows nothing of beams or plans: it imports no layer above it, only the package
beside it, ``common`` (the error root, atomic writes), and reads no environment
variable: the caller passes the build cache (:class:`BuildCache`), the platforms
and the generator's name (``ModelTable.generator``), so it could be lifted out as a
library of its own. The FMU folders ``fmu_planner/fmu`` and
``plant/fmu`` build on it.

Declare the variables once in a :class:`ModelTable`, write a small model C
file against the contract in ``c/fmu_model.h``, and :func:`build_fmu` generates
config.h and modelDescription.xml, compiles the model with the shared FMI 2/3
entry points (``c/``) for every desktop platform (``platforms.py``: zig's cross
compiler, a content-addressed build cache), documents it (``docs.py``), zips the
FMU with its sources and validates it with fmpy (in full once per variable
table). ``examples/oscillator.py`` (with ``oscillator.c``) is the template for a new model;
a new FMI feature goes into ``c/`` (entry points) and ``describe.py``.
"""
from .build import FmuBuildError, build_fmu, compile_sources
from .codegen import config_header
from .describe import build_description, model_description
from .docs import Documentation
from .platforms import BuildCache
from .table import DefaultExperiment, InternalField, ModelTable, Variable

__all__ = [
    "BuildCache", "DefaultExperiment", "Documentation", "FmuBuildError", "InternalField", "ModelTable", "Variable",
    "build_description", "build_fmu", "compile_sources", "config_header", "model_description",
]
