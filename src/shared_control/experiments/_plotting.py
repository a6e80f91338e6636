"""Axis styling shared by the report's figures."""

from __future__ import annotations

import numpy as np
from matplotlib.ticker import PercentFormatter

__all__ = ["percent_axis"]


def percent_axis(ax, label: str | None = None) -> None:
    """A 0-100% y axis (data are fractions) with 10 pt ticks and an optional label."""
    ax.set_ylim(0, 1.04)
    ax.set_yticks(np.linspace(0, 1, 6))
    ax.yaxis.set_major_formatter(PercentFormatter(xmax=1, decimals=0))
    ax.tick_params(labelsize=10)
    if label:
        ax.set_ylabel(label, fontsize=10)
