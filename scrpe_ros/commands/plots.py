"""Plots of the command line (matplotlib, Agg backend), written atomically."""

import os
from typing import TYPE_CHECKING

from ..files import atomic_open

if TYPE_CHECKING:  # a type only: importing bag/ would slow every command
    from ..bag.processing import BagSummary


def write_plot(path: str, summary: 'BagSummary', title: str = '') -> None:
    """Both error magnitudes (mm, mrad) over time (s from the first stamp) as a PNG."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    # A long bag is drawn by its min/max envelope (MessageSeries.plot_points): the same
    # picture, without millions of points in memory.
    (t_position, position), (t_orientation, orientation) = summary.series.plot_points()
    figure, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
    top.plot(t_position, position * 1e3, lw=0.8)
    top.set_ylabel('position error [mm]')
    bottom.plot(t_orientation, orientation * 1e3, lw=0.8, color='tab:red')
    bottom.set_ylabel('orientation error [mrad]')
    bottom.set_xlabel('time since first stamp [s]')
    top.set_title(title)
    for axes in (top, bottom):
        axes.grid(True, alpha=0.3)
    figure.tight_layout()
    save_figure(figure, path, dpi=100, default_format='png')


def save_figure(figure, path: str, default_format: str = 'png', **kwargs) -> None:
    """Write a matplotlib figure atomically, in the format its extension names; close it."""
    from matplotlib import pyplot as plt
    extension = os.path.splitext(path)[1].lower().lstrip('.')
    supported = figure.canvas.get_supported_filetypes()
    fmt = extension if extension in supported else default_format
    try:
        with atomic_open(path, 'wb') as stream:
            figure.savefig(stream, format=fmt, **kwargs)
    finally:
        plt.close(figure)
