"""The one epilogue of every figure file: lay out, write, release."""

from __future__ import annotations

from pathlib import Path

#: Resolution of the figure files [dots per inch].
DPI = 110


def save_figure(fig, path: Path, dpi: int = DPI, tight: bool = True) -> Path:
    """Write ``fig`` to ``path`` and close it (``tight``: ``tight_layout`` first).

    A figure laid out by hand (``subplots_adjust``, a 3-D view) passes ``tight=False``.
    """
    import matplotlib.pyplot as plt

    if tight:
        fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return Path(path)
