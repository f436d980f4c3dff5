"""The success map of a Monte-Carlo study over the rotor-geometry plane."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from drrs.montecarlo.distribution import MIN_GEOMETRY_SINE
from drrs.montecarlo.report import plant_failure_reason
from drrs.plots.style import _plt, describe_title

#: Failure reasons of a Monte-Carlo run, in the order a plant's reason is chosen.
FAILURE_STYLES = {
    "nonfinite": ("X", "tab:red", "diverged (nonfinite)"),
    "phi_v_limit": ("^", "tab:orange", "pitch limit reached (phi_v_limit)"),
    "error": ("o", "tab:purple", "error too large"),
}


def plot_montecarlo(
    report: Mapping[str, Any],
    *,
    title: str = "",
    plant: str | None = None,
    fig: Any = None,
) -> Any:
    """Plant success of a Monte-Carlo study over the ``(beta_a, beta_b)`` plane.

    The band ``|sin(beta_a - beta_b)| < 0.25``, which the study's distribution
    excludes (rotors nearly parallel: the allocation is close to singular), is
    shaded. Failed plants are marked by reason: the run diverged
    (``nonfinite``), reached the pitch limit (``phi_v_limit``), or ended with
    an error above the criterion; a plant with several failed runs shows the
    most severe. Infeasible plants (the oracle fails them too) have a marker
    of their own; the title gives the sample rate and effects of a rig study.

    Parameters
    ----------
    report : mapping
        The report of :func:`drrs.montecarlo.run_study`.
    title : str
        Figure title (default: controller, success rate with its 95 % interval, n).
    plant : str, optional
        The plant model, for the title (default the report's ``plant``, if any).
    fig : matplotlib Figure, optional
        Drawn into if given.

    """
    plant = plant or report.get("plant")
    runs = report["runs"]
    n = int(report["n"])
    ba = np.array([runs[2 * i]["plant"]["beta_a"] for i in range(n)])
    bb = np.array([runs[2 * i]["plant"]["beta_b"] for i in range(n)])
    ok = np.array(report["plant_success"], dtype=bool)
    reasons = [plant_failure_reason(runs[2 * i : 2 * i + 2]) for i in range(n)]
    infeasible = np.array(report.get("plant_infeasible") or [False] * n, dtype=bool)
    for i in np.flatnonzero(infeasible):
        reasons[i] = "infeasible"
    fig = fig if fig is not None else _plt().figure(figsize=(7.8, 5.6))
    ax = fig.subplots()
    g = np.linspace(-math.pi, math.pi, 361)
    ga, gb = np.meshgrid(g, g)
    band = (np.abs(np.sin(ga - gb)) < MIN_GEOMETRY_SINE).astype(float)
    ax.contourf(ga, gb, band, levels=[0.5, 1.5], colors=["0.85"])
    ax.plot(
        [],
        [],
        "s",
        color="0.85",
        ms=9,
        label=f"excluded: |sin(beta_a - beta_b)| < {MIN_GEOMETRY_SINE:g}",
    )
    ax.scatter(ba[ok], bb[ok], s=12, c="tab:green", label=f"success ({int(ok.sum())})", zorder=3)
    for key, (marker, color, text) in FAILURE_STYLES.items():
        sel = np.array([r == key for r in reasons], dtype=bool)
        if sel.any():
            hollow = marker == "o"
            ax.scatter(
                ba[sel], bb[sel], s=30, marker=marker, zorder=4,
                facecolors="none" if hollow else color, edgecolors=color,
                label=f"failed: {text} ({int(sel.sum())})",
            )  # fmt: skip
    if infeasible.any():
        ax.scatter(
            ba[infeasible], bb[infeasible], s=30, marker="s", zorder=4, facecolors="none",
            edgecolors="0.35", label=f"infeasible: the oracle fails too ({int(infeasible.sum())})",
        )  # fmt: skip
    ax.set_xlim(-math.pi, math.pi)
    ax.set_ylim(-math.pi, math.pi)
    ax.set_aspect("equal")
    ticks = [-math.pi, -math.pi / 2, 0.0, math.pi / 2, math.pi]
    names = [r"$-\pi$", r"$-\pi/2$", "0", r"$\pi/2$", r"$\pi$"]
    ax.set_xticks(ticks, names)
    ax.set_yticks(ticks, names)
    ax.set_xlabel(r"$\beta_a$ [rad]")
    ax.set_ylabel(r"$\beta_b$ [rad]")
    ax.grid(True, alpha=0.2)
    lo, hi = report["ci95"]
    head = title or (
        f"Monte-Carlo: success {100 * report['success_rate']:.1f} % "
        f"(95 % CI {100 * lo:.1f}-{100 * hi:.1f} %), n = {n}"
    )
    if not title and infeasible.any():
        rf, cf = report.get("success_rate_feasible"), report.get("ci95_feasible")
        head += f"; {int(infeasible.sum())} infeasible"
        if rf is not None and cf is not None:
            head += f", {100 * rf:.1f} % of feasible ({100 * cf[0]:.1f}-{100 * cf[1]:.1f} %)"
    if not title and report.get("rate") is not None:
        eff = report.get("effects") or {}
        name = eff.get("preset") or ("custom effects" if eff.get("values") else "ideal")
        rig = f"{name} effects" + (" scaled per plant" if eff.get("scaling") else "")
        head += f"\nsampled at {float(report['rate']):g} Hz, {rig}"
    if not title and (report.get("initial") or {}).get("mode") == "random":
        head += (
            ", random initial state"
            if report.get("rate") is not None
            else ("\nrandom initial state")
        )
    fig.suptitle(
        describe_title(head, controllers=[str(report["controller"])], plant=plant), fontsize=10
    )
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False)
    fig.text(
        0.99, 0.01, "a plant succeeds when its step and harmonic runs both do",
        ha="right", va="bottom", fontsize=7, style="italic",
    )  # fmt: skip
    fig.tight_layout()
    return fig
