# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""Plots of the command line (matplotlib, Agg backend), written atomically."""

import io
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


def plot_formats() -> dict:
    """Return the formats matplotlib writes, {extension: description}."""
    from matplotlib.backend_bases import FigureCanvasBase
    return FigureCanvasBase.get_supported_filetypes()


def check_plot_path(path, option: str = '--plot') -> None:
    """
    Refuse a plot path whose extension names no format matplotlib writes (before any work).

    A path without an extension is written as PNG.
    """
    if not path:
        return
    extension = os.path.splitext(path)[1].lower().lstrip('.')
    if extension and extension not in plot_formats():
        raise ValueError(f'{option} {path}: unknown plot format {extension!r} (the '
                         f'extension names it: {", ".join(sorted(plot_formats()))})')


def figure_bytes(figure, path: str, default_format: str = 'png', **kwargs) -> bytes:
    """Render a figure in the format ``path``'s extension names (as save_figure); close it."""
    from matplotlib import pyplot as plt
    check_plot_path(path)
    extension = os.path.splitext(path)[1].lower().lstrip('.')
    buffer = io.BytesIO()
    try:
        figure.savefig(buffer, format=extension or default_format, **kwargs)
    finally:
        plt.close(figure)
    return buffer.getvalue()


def save_figure(figure, path: str, default_format: str = 'png', **kwargs) -> None:
    """
    Write a matplotlib figure atomically, in the format its extension names; close it.

    No extension: ``default_format``; an unknown one is refused (:func:`check_plot_path`).
    """
    from matplotlib import pyplot as plt
    extension = os.path.splitext(path)[1].lower().lstrip('.')
    fmt = extension or default_format
    try:
        check_plot_path(path)
        with atomic_open(path, 'wb') as stream:
            figure.savefig(stream, format=fmt, **kwargs)
    finally:
        plt.close(figure)
