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


def plot_llr(path: str | Path, t: np.ndarray, llr: np.ndarray, threshold: float | np.ndarray,
             names: Sequence[str], title: str = '', events: Sequence[tuple[float, str]] = (),
             log: bool | None = None) -> None:
    """
    Every sensor's LLR against t with the threshold B; ``events`` as (stamp, label) marks.

    ``log=None`` picks a log scale when the LLR exceeds 100 B (Fig. 5 reaches 5e5).
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 4.5))
    t = np.asarray(t)
    llr = np.asarray(llr)
    for i, name in enumerate(names):
        ax.plot(t, llr[:, i], lw=1.0, label=name)
    b = np.broadcast_to(np.asarray(threshold, float), t.shape)
    ax.plot(t, b, 'k--', lw=1.0, label='threshold B')
    for stamp, label in events:
        ax.axvline(stamp, color='r', lw=0.8, alpha=0.6)
        ax.annotate(
            label,
            (stamp, ax.get_ylim()[1]),
            fontsize=7,
            color='r',
            rotation=90,
            va='top',
            ha='right',
        )
    finite = llr[np.isfinite(llr)]
    top = float(finite.max()) if finite.size else 0.0
    bmax = float(np.nanmax(b)) if b.size else 0.0
    if log if log is not None else (bmax > 0 and top > 100 * bmax):
        ax.set_yscale('symlog', linthresh=max(bmax, 1e-9))
    ax.set_ylim(bottom=0.0)  # every statistic is >= 0 (a CUSUM)
    ax.set_xlabel('time (s)')
    ax.set_ylabel('LLR')
    ax.set_title(title or 'log-likelihood ratio per sensor')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=4, loc='upper left')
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
) -> None:
    """Raw (and modified) parity per sensor in deg/h, one panel per sensor."""
    plt = _plt()
    m = len(names)
    cols = 2 if m > 3 else 1
    rows = math.ceil(m / cols)
    fig, axes = plt.subplots(
        rows, cols, figsize=(10, 1.8 * rows + 0.8), sharex=True, squeeze=False
    )
    for i, name in enumerate(names):
        ax = axes[i // cols][i % cols]
        ax.plot(t, raw[:, i] / DEG_H, lw=0.6, label='raw parity')
        if modified is not None:
            ax.plot(t, modified[:, i] / DEG_H, lw=0.6, label=modified_label)
        ax.set_ylabel(f'{name}\n(deg/h)', fontsize=8)
        ax.grid(alpha=0.3)
        if i == 0:
            ax.legend(fontsize=7, loc='upper right')
    for j in range(m, rows * cols):
        axes[j // cols][j % cols].axis('off')
    for ax in axes[-1]:
        ax.set_xlabel('time (s)')
    fig.suptitle(title or 'parity vector components')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
