"""The figures' baseline layout: matplotlib's constrained layout, as flatbeam drew them before its explicit
margins (integration/plots.py places every axes itself in one pass). Kept here, where the benchmark
compares against it, not as an option of the product.

    use_constrained_layout()    # in this process: every reproduce figure drawn with constrained layout
    python benchmarks/_constrained_layout.py reproduce --out DIR   # the CLI with that layout
"""

from __future__ import annotations

import sys
from contextlib import contextmanager


@contextmanager
def constrained_figure(path, title: str, nrows: int = 1, ncols: int = 1, width: float | None = None,
                       height: float | None = None, sharex: bool | str = True, mosaic=None, margins=None,
                       **subplot_kw):
    """flatbeam.integration.plots._figure with matplotlib's constrained layout (``margins`` and a
    block's ``fig.explicit_layout`` are ignored: the engine places everything)."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from flatbeam.common.files import atomic_write
    from flatbeam.integration import plots

    with matplotlib.rc_context(plots.STYLE):
        fig = Figure(figsize=(width or plots.WIDTH, height or 2.3 * nrows + 0.9), layout="constrained")
        FigureCanvasAgg(fig)
        if mosaic is not None:
            axes = fig.subplot_mosaic(mosaic, **subplot_kw)
        else:
            axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False, **subplot_kw)
        yield fig, axes
        fig.suptitle(title)
        atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=plots.DPI, format="png"))


def use_constrained_layout() -> None:
    """Draw every figure of this process with the baseline layout (the comparison's with tight_layout)."""
    from flatbeam.integration import comparison, plots

    plots._figure = constrained_figure
    comparison._place = lambda fig, column: fig.tight_layout()


if __name__ == "__main__":
    from flatbeam.common import blas  # noqa: F401  (one BLAS thread, as the CLI, before numpy loads)

    use_constrained_layout()
    from flatbeam.integration.cli import main

    sys.exit(main(sys.argv[1:]))
