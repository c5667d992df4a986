"""Imported first by the command line (integration/cli.py), for its effect: one BLAS thread.

The plant's small dense products only lose to thread start-up on more threads. OpenBLAS reads the
setting once, when numpy is first imported, so this runs before any module that imports numpy; a
value the user set is kept (common/settings.py).
"""
from .settings import one_blas_thread

one_blas_thread()
