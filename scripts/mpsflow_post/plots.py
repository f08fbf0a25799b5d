"""matplotlib without a display, and the saving of a figure."""
from pathlib import Path


def pyplot():
    """matplotlib.pyplot on the Agg backend (no display needed)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save(fig, png, dpi=110):
    """Writes the figure to png (making its folder) and says so."""
    png = Path(png)
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=dpi)
    print(f"wrote {png}")


def time_series(ax, t, y, label=None, ylabel=None, **kw):
    """One line against time, with the axes' usual labels and grid."""
    ax.plot(t, y, label=label, **kw)
    ax.set_xlabel("t [s]")
    if ylabel:
        ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
