"""Figures of runs: responses, estimates, a recorded run, comparisons, plant overlays."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from drrs.plots.style import (
    THETA_LABELS,
    THETA_UNITS,
    _as_run,
    _draw_angles,
    _draw_errors,
    _draw_rotors,
    _finish,
    _note,
    _omega_label,
    _plt,
    _scale_note,
    describe_title,
)
from drrs.runio import Run
from drrs.simulation import Result


def plot_response(
    runs: Sequence[tuple[str, Result]],
    *,
    title: str = "",
    fig: Any = None,
    plant: str | None = None,
    errors: bool = True,
    rotor_scale: str = "auto",
    error_scale: str = "symlog",
    note: str = "",
) -> Any:
    """Response figure (angles, tracking errors, rotor speeds) of one or more runs.

    Parameters
    ----------
    runs : sequence of (label, Result)
        One line per run in each panel; labels appear in the legend when there
        is more than one run. A :class:`~drrs.runio.Run` may stand for a Result.
    title : str
        Figure title; a second line names the controller(s) and ``plant``.
    fig : matplotlib Figure, optional
        Drawn into if given.
    plant : str, optional
        Name of the plant model (``"gimbal"``, ``"paper"``) for the title.
    errors : bool
        Draw the tracking-error panels ``r - y`` (where the command is known).
    rotor_scale : {"auto", "linear", "symlog", "log"}
        Axis of the rotor speeds; ``"auto"``: symlog when the traces span more
        than a decade (:func:`rotor_scale_for`).
    error_scale : {"symlog", "linear"}
        Axis of the errors; symlog (linear within 1e-3 rad) shows a steady
        error of a few hundredths beside the initial transient.
    note : str
        A line printed under the panels.

    Returns
    -------
    matplotlib Figure

    """
    rs = [(label, _as_run(res, label)) for label, res in runs]
    multi = len(rs) > 1
    with_errors = errors and any(r.r is not None for _, r in rs)
    nrows = 3 if with_errors else 2
    fig = (
        fig if fig is not None else _plt().figure(figsize=(10, 3.0 * nrows + (0.4 if note else 0)))
    )
    axes = np.asarray(fig.subplots(nrows, 2, sharex=True))
    _draw_angles(axes[0], rs, multi)
    specs = [(r"$\phi_v$ [rad]", "pitch"), (r"$\phi_h$ [rad]", "yaw")]
    if with_errors:
        _draw_errors(axes[1], rs, multi, error_scale)
        specs += [(r"$r_v - \phi_v$ [rad]", "pitch error"), (r"$r_h - \phi_h$ [rad]", "yaw error")]
    used = _draw_rotors(axes[-1], rs, multi, rotor_scale)
    tail = _scale_note(used)
    what = rs[0][1].omega_label if rs else "rotor speed"
    specs += [
        (_omega_label("a", used), f"{what} a{tail}"),
        (_omega_label("b", used), f"{what} b{tail}"),
    ]
    _finish(list(axes.ravel()), specs)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    axes[0, 0].legend(loc="best", fontsize=8)
    if multi:
        axes[0, 0].text(
            0.99, 0.02, "dashed: command", transform=axes[0, 0].transAxes,
            ha="right", va="bottom", fontsize=8,
        )  # fmt: skip
    full = describe_title(title, controllers=[r.controller for _, r in rs], plant=plant)
    if full:
        fig.suptitle(full, fontsize=11)
    _note(fig, note)
    fig.tight_layout(rect=(0, 0.03 if note else 0, 1, 1))
    return fig


def _draw_estimates(axes: Sequence[Any], run: Run, *, legend: bool = True) -> None:
    assert run.theta_hat is not None
    for i, ax in enumerate(axes):
        ax.plot(run.t, run.theta_hat[:, i], label="estimate")
        if run.theta_true is not None:
            ax.axhline(run.theta_true[i], color="k", ls=":", lw=1, label="true")
        ax.set_ylabel(THETA_LABELS[i] + " " + THETA_UNITS[i], fontsize=8)
        ax.grid(True, alpha=0.3)
    if legend:
        axes[0].legend(loc="best", fontsize=8)


def plot_estimates(
    res: Result, *, title: str = "", fig: Any = None, plant: str | None = None
) -> Any:
    r"""Six panels of :math:`\hat\Theta_i(t)` with the true values dotted.

    ``plant`` names the plant model in the title.
    """
    run = _as_run(res)
    fig = fig if fig is not None else _plt().figure(figsize=(10, 7))
    axes = np.asarray(fig.subplots(3, 2, sharex=True)).ravel()
    _draw_estimates(list(axes), run)
    for ax in axes[-2:]:
        ax.set_xlabel("t [s]")
    full = describe_title(title, controllers=[run.controller], plant=plant)
    if full:
        fig.suptitle(full, fontsize=11)
    fig.text(
        0.5, 0.005,
        r"$\Theta = [\Theta_1, \Theta_2]$: $\hat\Theta_1, \hat\Theta_2$ the inertia ratios, "
        r"$\hat\Theta_3, \ldots, \hat\Theta_6$ the input matrix $\Theta_2$ row by row",
        ha="center", va="bottom", fontsize=8,
    )  # fmt: skip
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    return fig


def plot_run(
    run: Run | Result,
    *,
    title: str = "",
    plant: str | None = None,
    rotor_scale: str = "auto",
    error_scale: str = "symlog",
    fig: Any = None,
) -> Any:
    r"""Every panel of one run: angles, error, rates, rotor speeds, :math:`\hat\Theta_i`.

    The error panels need the reference (:attr:`Run.r`), the rate, rotor and
    estimate panels the columns that hold them; panels without data are left
    out. This is the figure of ``drrs plot``.
    """
    run = _as_run(run)
    groups: list[str] = ["angles"]
    if run.r is not None:
        groups.append("errors")
    if run.dphi is not None:
        groups.append("rates")
    if run.omega is not None:
        groups.append("rotors")
    if run.theta_hat is not None:
        groups.append("estimates")
    nrows = len(groups)
    fig = fig if fig is not None else _plt().figure(figsize=(11, 2.6 * nrows + 0.6))
    axes = np.asarray(fig.subplots(nrows, 2, sharex=True)).reshape(nrows, 2)
    rs = [(run.label, run)]
    specs: list[tuple[str, str]] = []
    flat: list[Any] = []
    for row, g in zip(axes, groups, strict=True):
        flat += list(row)
        if g == "angles":
            _draw_angles(row, rs, False)
            row[0].legend(loc="best", fontsize=8)
            meas = "measured " if run.kind == "recording" else ""
            specs += [(r"$\phi_v$ [rad]", f"{meas}pitch"), (r"$\phi_h$ [rad]", f"{meas}yaw")]
        elif g == "errors":
            _draw_errors(row, rs, False, error_scale)
            specs += [
                (r"$r_v - \phi_v$ [rad]", "pitch error"),
                (r"$r_h - \phi_h$ [rad]", "yaw error"),
            ]
        elif g == "rates":
            assert run.dphi is not None
            for k in range(2):
                row[k].plot(run.t, run.dphi[:, k], color="C2")
            est = "estimated " if run.kind == "recording" else ""
            specs += [
                (r"$\dot\phi_v$ [rad/s]", f"{est}pitch rate"),
                (r"$\dot\phi_h$ [rad/s]", f"{est}yaw rate"),
            ]
        elif g == "rotors":
            used = _draw_rotors(row, rs, False, rotor_scale)
            tail = _scale_note(used)
            specs += [
                (_omega_label("a", used), f"{run.omega_label} a{tail}"),
                (_omega_label("b", used), f"{run.omega_label} b{tail}"),
            ]
        else:
            assert run.theta_hat is not None
            for i in range(2):
                row[0].plot(run.t, run.theta_hat[:, i], color=f"C{i}", label=THETA_LABELS[i])
            for i in range(2, 6):
                row[1].plot(run.t, run.theta_hat[:, i], color=f"C{i}", label=THETA_LABELS[i])
            if run.theta_true is not None:
                for i in range(6):
                    row[0 if i < 2 else 1].axhline(run.theta_true[i], color=f"C{i}", ls=":", lw=1)
            for ax in row:
                ax.legend(loc="best", fontsize=7, ncol=2)
            specs += [
                (THETA_UNITS[0], r"estimates $\hat\Theta_1, \hat\Theta_2$ (inertia ratios)"),
                (r"[(rad/s$^2$)/(rad/s)$^2$]", r"estimates $\hat\Theta_3, \ldots, \hat\Theta_6$"),
            ]
    _finish(flat, specs)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    head = title or run.label
    if run.command and not title:
        head = f"{head}: {run.command}"
    full = describe_title(head, controllers=[run.controller], plant=plant or run.plant)
    if full:
        fig.suptitle(full, fontsize=11)
    fig.tight_layout()
    return fig


def plot_comparison(
    results: Mapping[str, Result],
    *,
    title: str = "",
    plant: str | None = None,
    rotor_scale: str = "auto",
    fig: Any = None,
) -> Any:
    r"""Several controllers on the same command: angles, errors, rotors, estimate error.

    Parameters
    ----------
    results : mapping of label to Result
        E.g. ``{"paper": ..., "robust": ..., "oracle": ...}``, runs of the same
        plant and command.
    title : str
        Figure title (default: the command); a second line names the
        controllers and ``plant``.
    plant : str, optional
        The plant model, for the title.
    rotor_scale : {"auto", "linear", "symlog", "log"}
        Axis of the rotor speeds.
    fig : matplotlib Figure, optional
        Drawn into if given.

    Returns
    -------
    matplotlib Figure
        Four rows of two panels; the last row is the relative error of the
        estimate, :math:`\|\hat\Theta_2 - \Theta_2\| / \|\Theta_2\|` (log axis;
        a controller that uses the true value draws none and says so).

    """
    rs = [(label, _as_run(res, label)) for label, res in results.items()]
    fig = fig if fig is not None else _plt().figure(figsize=(11, 11))
    axes = np.asarray(fig.subplots(4, 2))
    for row in axes[:3]:
        row[1].sharex(row[0])
    _draw_angles(axes[0], rs, True, shared_reference=True)
    _draw_errors(axes[1], rs, True, "symlog")
    used = _draw_rotors(axes[2], rs, True, rotor_scale)
    exact = []
    for idx, (label, run) in enumerate(rs):
        if run.theta_hat is None or run.theta_true is None:
            continue
        th2 = run.theta_true[2:]
        err = np.linalg.norm(run.theta_hat[:, 2:] - th2, axis=1) / np.linalg.norm(th2)
        th1 = run.theta_true[:2]
        err1 = np.linalg.norm(run.theta_hat[:, :2] - th1, axis=1) / max(np.linalg.norm(th1), 1e-12)
        if np.all(err == 0) and np.all(err1 == 0):
            exact.append(label)
            continue
        axes[3, 0].plot(run.t, np.where(err1 > 0, err1, np.nan), color=f"C{idx % 10}", label=label)
        axes[3, 1].plot(run.t, np.where(err > 0, err, np.nan), color=f"C{idx % 10}", label=label)
    for ax in axes[3]:
        if ax.lines:
            ax.set_yscale("log")
        if exact:
            ax.text(
                0.01, 0.03, f"exact (uses the true Theta): {', '.join(exact)}",
                transform=ax.transAxes, ha="left", va="bottom", fontsize=8,
                bbox={"fc": "white", "ec": "0.7", "alpha": 0.9},
            )  # fmt: skip
    tail = _scale_note(used)
    _finish(
        list(axes.ravel()),
        [
            (r"$\phi_v$ [rad]", "pitch (dashed: command)"),
            (r"$\phi_h$ [rad]", "yaw (dashed: command)"),
            (r"$r_v - \phi_v$ [rad]", "pitch error"),
            (r"$r_h - \phi_h$ [rad]", "yaw error"),
            (_omega_label("a", used), f"rotor speed a{tail}"),
            (_omega_label("b", used), f"rotor speed b{tail}"),
            (
                r"relative error [-]",
                r"estimate error $\hat\Theta_1, \hat\Theta_2$ (inertia ratios)",
            ),
            (
                r"relative error [-]",
                r"estimate error $\hat\Theta_3, \ldots, \hat\Theta_6$ (input matrix)",
            ),
        ],
    )
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    for ax in axes[2]:
        ax.set_xlabel("t [s]")
    axes[0, 0].legend(loc="best", fontsize=8)
    head = title or (rs[0][1].command if rs else "")
    full = describe_title(head, controllers=[r.controller or label for label, r in rs], plant=plant)
    if full:
        fig.suptitle(full, fontsize=11)
    fig.tight_layout()
    return fig


def plot_plant_overlay(
    rows: Sequence[tuple[str, Result, Result]],
    *,
    title: str = "",
    fig: Any = None,
    controller: str | None = None,
) -> Any:
    """The same runs on the paper's model and on the physical gimbal, overlaid.

    Parameters
    ----------
    rows : sequence of (label, result on the paper's model, result on the gimbal)
        One row of panels per pair: ``phi_v`` and ``phi_h`` with the command
        dotted, and a third panel with the difference gimbal minus paper.
    title : str
        Figure title; a second line names the controller.
    fig : matplotlib Figure, optional
        Drawn into if given.
    controller : str, optional
        The controller to name in the title (default: the results').

    Returns
    -------
    matplotlib Figure

    """
    fig = fig if fig is not None else _plt().figure(figsize=(12, 3.2 * len(rows) + 0.6))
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
    names = [controller] if controller else [r[1].controller for r in rows]
    full = describe_title(title, controllers=names, plant="paper's model and gimbal")
    if full:
        fig.suptitle(full, fontsize=11)
    fig.tight_layout()
    return fig
