"""Sizes, resolutions and matplotlib styles of the figures, and the short labels of a trials axis:
what the figure list (``figures``) and the drawing (``figures.draw``) share."""

WIDTHS = {"single": 3.5, "double": 7.2}   # in: a journal's single column and full page width
WIDTH_RANGE = (1.0, 20.0)                 # in, for a width given as a number
DPI_RANGE = (50, 1200)
DEFAULT_DPI = 110
_PAPER_STYLE = {"font.size": 8, "axes.titlesize": 8, "axes.labelsize": 8, "xtick.labelsize": 7,
                "ytick.labelsize": 7, "legend.fontsize": 6.5, "figure.titlesize": 8, "lines.linewidth": 1.0,
                "lines.markersize": 3.5, "axes.linewidth": 0.6, "xtick.major.width": 0.6,
                "ytick.major.width": 0.6, "legend.frameon": False}
# matplotlib rc settings of each style; TrueType (42) fonts so the PDF's text stays text.
STYLES = {"default": {"legend.fontsize": "small", "pdf.fonttype": 42},
          "paper": {**_PAPER_STYLE, "pdf.fonttype": 42}}

def trials_label(trials) -> str:
    """300000 -> '300k', 1000000 -> '1M', 2500 -> '2.5k': short tick labels of a trials axis."""
    for size, suffix in ((1_000_000, "M"), (1_000, "k")):
        if abs(trials) >= size:
            return f"{trials / size:g}{suffix}"
    return f"{trials:g}"
