"""Test-session settings."""

import os
import sys
from pathlib import Path

# One BLAS thread: the plant's small dense solves run several times slower when OpenBLAS
# spreads them over the machine's two (shared) cores. Must precede the first numpy import.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

# the independent references in tests/ (reference.py, reference_plan.py) import as plain modules
sys.path.insert(0, str(Path(__file__).parent))
