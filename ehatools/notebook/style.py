"""Figure style for the workbook: small, labelled, reproducible PNGs.

The notebooks call :func:`use_workbook_style` once in their setup cell so that
committed figures stay small and look the same everywhere.
"""

__all__ = ["use_workbook_style"]


def use_workbook_style(dpi: int = 72, width: float = 7.0, height: float = 3.2) -> None:
    """Set matplotlib defaults for the workbook's figures.

    Parameters
    ----------
    dpi : int
        Resolution of inline figures [dots per inch]; 72 keeps committed PNGs small.
    width, height : float
        Default figure size [inch].
    """
    import matplotlib as mpl

    mpl.rcParams.update({
        "figure.dpi": dpi,
        "savefig.dpi": dpi,
        "figure.figsize": (width, height),
        "axes.grid": True,
        "grid.alpha": 0.3,
        "axes.titlesize": "medium",
        "legend.fontsize": "small",
        "figure.constrained_layout.use": True,
    })
