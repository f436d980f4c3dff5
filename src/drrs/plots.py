"""Figures with the paper's panels, each a function of results.

Response figures have four panels: a) ``phi_v``, b) ``phi_h``, c) ``w_a``,
d) ``w_b``; the command is drawn dashed. Estimate figures have one panel per
entry of ``Theta_hat`` with the true value dotted.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from drrs.simulation import Result

THETA_LABELS = (
    r"$\hat\Theta_{1,1}$",
    r"$\hat\Theta_{1,2}$",
    r"$\hat\Theta_{2}(1,1)$",
    r"$\hat\Theta_{2}(1,2)$",
    r"$\hat\Theta_{2}(2,1)$",
    r"$\hat\Theta_{2}(2,2)$",
)


def plot_response(runs: Sequence[tuple[str, Result]], *, title: str = "", fig: Any = None) -> Any:
    """Four-panel response figure (angles and rotor speeds) of one or more runs.

    Parameters
    ----------
    runs : sequence of (label, Result)
        One line per run in each panel; labels appear in the legend when there
        is more than one run.
    title : str
        Figure title.
    fig : matplotlib Figure, optional
        Drawn into if given.

    Returns
    -------
    matplotlib Figure

    """
    fig = fig if fig is not None else plt.figure(figsize=(10, 7))
    axes = fig.subplots(2, 2, sharex=True)
    panels = [
        (axes[0, 0], "a)", r"$\phi_v$ [rad]"),
        (axes[0, 1], "b)", r"$\phi_h$ [rad]"),
        (axes[1, 0], "c)", r"$\omega_a$ [rad/s]"),
        (axes[1, 1], "d)", r"$\omega_b$ [rad/s]"),
    ]
    multi = len(runs) > 1
    for idx, (label, res) in enumerate(runs):
        color = f"C{idx % 10}"
        for k in range(2):
            ax = panels[k][0]
            ax.plot(res.t, res.x[:, k], color=color, label=label if multi else "response")
            ax.plot(
                res.t,
                res.r[:, k],
                color=color if multi else "k",
                ls="--",
                lw=1,
                label=None if multi else "command",
            )
            panels[2 + k][0].plot(res.t, res.omega[:, k], color=color, label=label)
    for ax, tag, ylabel in panels:
        ax.set_ylabel(ylabel)
        ax.set_title(tag, loc="left")
        ax.grid(True, alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("t [s]")
    axes[0, 0].legend(loc="best", fontsize=8)
    if multi:
        axes[0, 0].text(
            0.99,
            0.02,
            "dashed: command",
            transform=axes[0, 0].transAxes,
            ha="right",
            va="bottom",
            fontsize=8,
        )
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_estimates(res: Result, *, title: str = "", fig: Any = None) -> Any:
    """Six panels of ``Theta_hat(t)`` with the true values dotted."""
    fig = fig if fig is not None else plt.figure(figsize=(10, 7))
    axes = np.asarray(fig.subplots(3, 2, sharex=True)).ravel()
    for i, ax in enumerate(axes):
        ax.plot(res.t, res.theta_hat[:, i], label="estimate")
        ax.axhline(res.theta_true[i], color="k", ls=":", lw=1, label="true")
        ax.set_ylabel(
            THETA_LABELS[i] + " [-]" if i < 2 else THETA_LABELS[i] + r" [s$^{-2}$/(rad/s)$^2$]",
            fontsize=8,
        )
        ax.grid(True, alpha=0.3)
    for ax in axes[-2:]:
        ax.set_xlabel("t [s]")
    axes[0].legend(loc="best", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_plant_overlay(
    rows: Sequence[tuple[str, Result, Result]], *, title: str = "", fig: Any = None
) -> Any:
    """The same runs on the paper's model and on the physical gimbal, overlaid.

    Parameters
    ----------
    rows : sequence of (label, result on the paper's model, result on the gimbal)
        One row of panels per pair: ``phi_v`` and ``phi_h`` with the command
        dotted, and a third panel with the difference gimbal minus paper.
    title : str
        Figure title.
    fig : matplotlib Figure, optional
        Drawn into if given.

    Returns
    -------
    matplotlib Figure

    """
    fig = fig if fig is not None else plt.figure(figsize=(12, 3.2 * len(rows) + 0.6))
    axes = np.asarray(fig.subplots(len(rows), 3, sharex=True)).reshape(len(rows), 3)
    for i, (label, paper, gimbal) in enumerate(rows):
        for k, name in enumerate((r"$\phi_v$ [rad]", r"$\phi_h$ [rad]")):
            ax = axes[i, k]
            ax.plot(paper.t, paper.x[:, k], color="C0", label="paper's model")
            ax.plot(gimbal.t, gimbal.x[:, k], color="C3", ls="-.", label="gimbal (physical)")
            ax.plot(paper.t, paper.r[:, k], color="k", ls=":", lw=1, label="command")
            ax.set_ylabel(name)
            ax.set_title(f"{label}: {name.split(' ')[0]}", loc="left", fontsize=9)
            ax.grid(True, alpha=0.3)
        ax = axes[i, 2]
        n = min(paper.t.size, gimbal.t.size)
        for k, name in enumerate((r"$\phi_v$", r"$\phi_h$")):
            ax.plot(paper.t[:n], gimbal.x[:n, k] - paper.x[:n, k], color=f"C{k}", label=name)
        ax.set_ylabel("gimbal - paper [rad]")
        ax.set_title(f"{label}: difference", loc="left", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[0, 0].legend(loc="best", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def save(fig: Any, path: str) -> None:
    """Save ``fig`` as PNG atomically and close it."""
    from drrs.atomic import atomic_write

    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    finally:
        plt.close(fig)
