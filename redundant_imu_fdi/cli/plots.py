"""
Figures of a run: LLR against time with B (Figs. 5, 7, 8, 9), parity per sensor (Figs. 4, 6).

Inputs are plain arrays (t (n,), llr / parity (n, m)) so the replay and the results
page draw the same pictures. Parity is shown in deg/h, as the paper does.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np

from ..units import DEG_H


def _plt():
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt


#: what marks the threshold and the events: black and grey, never a sensor's colour
THRESHOLD_STYLE = {'color': 'k', 'ls': '--', 'lw': 1.0}
EVENT_STYLE = {'color': '0.35', 'ls': ':', 'lw': 1.2}


def sensor_colours(m: int) -> list:
    """
    M colours, none repeated and none black or grey (the threshold's and the events').

    tab10 without its grey for up to 9, tab20 without its greys for up to 18, else m hues.
    """
    import matplotlib

    if m <= 9:
        base = [c for k, c in enumerate(matplotlib.colormaps['tab10'].colors) if k != 7]
    elif m <= 18:
        base = [c for k, c in enumerate(matplotlib.colormaps['tab20'].colors) if k not in (14, 15)]
    else:
        cmap = matplotlib.colormaps['turbo']
        base = [cmap(0.05 + 0.9 * k / (m - 1)) for k in range(m)]
    return list(base[:m])


def _legend_outside(ax, fontsize: int = 8, order: Sequence[str] = ()) -> None:
    """Put the legend right of the axes, clear of the data (``order``: these labels first)."""
    handles, labels = ax.get_legend_handles_labels()
    by = dict(zip(labels, handles))
    first = {k: by[k] for k in order if k in by}
    by = {**first, **{k: v for k, v in by.items() if k not in first}}
    ax.legend(by.values(), by.keys(), fontsize=fontsize, loc='upper left',
              bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
              ncol=1 if len(by) <= 16 else 2)


def mark_events(ax, events: Sequence[tuple[float, str]]) -> None:
    """Vertical lines at the events, labelled above the axes (never over the data)."""
    for k, (stamp, label) in enumerate(events):
        ax.axvline(stamp, **EVENT_STYLE)
        ax.annotate(label, (stamp, 1.0), xycoords=('data', 'axes fraction'),
                    xytext=(0, 3 + 10 * (k % 3)), textcoords='offset points', fontsize=8,
                    color='0.2', ha='center', va='bottom', annotation_clip=False)


def plot_llr(path: str | Path, t: np.ndarray, llr: np.ndarray, threshold: float | np.ndarray,
             names: Sequence[str], title: str = '', events: Sequence[tuple[float, str]] = (),
             log: bool | None = None, highlight: Sequence[int] = ()) -> None:
    """
    Every sensor's LLR against t with the threshold B; ``events`` as (stamp, label) marks.

    ``log=None`` picks a log scale when the LLR exceeds 100 B (Fig. 5 reaches 5e5). NaN (an
    isolated sensor) is a gap. ``highlight``: sensors (the faulty ones) drawn last, on top.
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(10, 4.8))
    t = np.asarray(t)
    llr = np.asarray(llr)
    colours = sensor_colours(len(names))
    top_set = [i for i in highlight if 0 <= i < len(names)]
    order = [i for i in range(len(names)) if i not in top_set] + top_set
    for i in order:
        on_top = i in top_set
        ax.plot(t, llr[:, i], lw=1.8 if on_top else 1.0, color=colours[i], label=names[i],
                zorder=3 if on_top else 2)
    b = np.broadcast_to(np.asarray(threshold, float), t.shape)
    ax.plot(t, b, label='threshold B', zorder=4, **THRESHOLD_STYLE)
    finite = llr[np.isfinite(llr)]
    top = float(finite.max()) if finite.size else 0.0
    bmax = float(np.nanmax(b)) if b.size and np.isfinite(b).any() else 0.0
    if log if log is not None else (bmax > 0 and top > 100 * bmax):
        ax.set_yscale('symlog', linthresh=max(bmax, 1e-9))
    ax.set_ylim(bottom=0.0)  # every statistic is >= 0 (a CUSUM)
    if events:
        ax.plot([], [], label='event', **EVENT_STYLE)
    mark_events(ax, events)
    ax.set_xlabel('time (s)')
    ax.set_ylabel('LLR')
    ax.set_title(title or 'log-likelihood ratio per sensor', pad=14 + 10 * min(len(events), 3))
    ax.grid(alpha=0.3)
    _legend_outside(ax, order=names)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_parity(
    path: str | Path,
    t: np.ndarray,
    raw: np.ndarray,
    modified: np.ndarray | None,
    names: Sequence[str],
    title: str = '',
    modified_label: str = 'modified parity',
    events: Sequence[tuple[float, str]] = (),
) -> None:
    """Raw (and modified) parity per sensor in deg/h, one panel per sensor; NaN is a gap."""
    plt = _plt()
    m = len(names)
    cols = 2 if m > 3 else 1
    rows = math.ceil(m / cols)
    fig, axes = plt.subplots(
        rows, cols, figsize=(10, 1.8 * rows + 1.2), sharex=True, squeeze=False
    )
    for i, name in enumerate(names):
        ax = axes[i // cols][i % cols]
        ax.plot(t, raw[:, i] / DEG_H, lw=0.6, color='tab:blue', label='raw parity')
        if modified is not None:
            ax.plot(t, modified[:, i] / DEG_H, lw=0.6, color='tab:orange', label=modified_label)
        for stamp, _ in events:
            ax.axvline(stamp, **EVENT_STYLE)
        ax.set_ylabel(f'{name}\n(deg/h)', fontsize=8)
        ax.grid(alpha=0.3)
    for j in range(m, rows * cols):
        axes[j // cols][j % cols].axis('off')
    for ax in axes[-1]:
        ax.set_xlabel('time (s)')
    handles, labels = axes[0][0].get_legend_handles_labels()
    if events:
        handles.append(axes[0][0].plot([], [], **EVENT_STYLE)[0])
        labels.append('; '.join(label for _, label in events[:3])
                      + (' ...' if len(events) > 3 else ''))
    fig.suptitle(title or 'parity vector components')
    fig.legend(handles, labels, fontsize=8, loc='upper center', ncol=len(handles),
               bbox_to_anchor=(0.5, 0.965))
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    fig.savefig(path, dpi=100)
    plt.close(fig)
