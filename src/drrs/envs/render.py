"""A picture of the arm: oblique 3D view with its two tilted rotors, as an RGB array.

Frames (module notes of :mod:`drrs.model`): yaw ``phi_h`` about the vertical,
then pitch ``phi_v`` about the arm's pitch axis ``j_C``. In the world frame
(``z`` up)::

    i_C = Rz(phi_h) [c, 0, -s],  j_C = Rz(phi_h) [0, 1, 0],  k_C = Rz(phi_h) [s, 0, c]

Rotor ``a`` sits at ``-i_C``, rotor ``b`` at ``+i_C`` (the arm is drawn with unit
half-length), each a disc normal to its axis ``cos(beta) k_C - sin(beta) j_C``.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
UInt8Array = NDArray[np.uint8]

#: Camera: azimuth and elevation of the oblique view [rad].
_AZIMUTH = math.radians(-55.0)
_ELEVATION = math.radians(25.0)


def _rz(a: float) -> FloatArray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def arm_frame(phi_v: float, phi_h: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """World components of ``i_C, j_C, k_C`` at the angles ``(phi_v, phi_h)``."""
    c, s = math.cos(phi_v), math.sin(phi_v)
    r = _rz(phi_h)
    return r @ np.array([c, 0.0, -s]), r @ np.array([0.0, 1.0, 0.0]), r @ np.array([s, 0.0, c])


def _project(p: FloatArray) -> FloatArray:
    """Orthographic projection of world points (..., 3) onto the screen (..., 2)."""
    ca, sa = math.cos(_AZIMUTH), math.sin(_AZIMUTH)
    ce, se = math.cos(_ELEVATION), math.sin(_ELEVATION)
    right = np.array([-sa, ca, 0.0])
    up = np.array([-se * ca, -se * sa, ce])
    return np.stack([p @ right, p @ up], axis=-1)


def render_arm(
    phi_v: float,
    phi_h: float,
    beta_a: float,
    beta_b: float,
    *,
    reference: tuple[float, float] | None = None,
    label: str = "",
    width: int = 480,
    height: int = 360,
) -> UInt8Array:
    """Draw the arm at ``(phi_v, phi_h)``; returns an array (height, width, 3) of uint8.

    ``reference``, if given, is drawn as a dashed arm at the commanded angles.
    """
    dpi = 100
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.set_xlim(-1.5, 1.5)
    ax.set_ylim(-1.5 * height / width, 1.5 * height / width)
    ax.set_aspect("equal")
    ax.axis("off")
    # ground circle and stand
    th = np.linspace(0.0, 2.0 * math.pi, 65)
    ground = np.stack([1.2 * np.cos(th), 1.2 * np.sin(th), np.full_like(th, -0.9)], axis=-1)
    g2 = _project(ground)
    ax.plot(g2[:, 0], g2[:, 1], color="0.85", lw=1.0)
    stand = _project(np.array([[0.0, 0.0, -0.9], [0.0, 0.0, 0.0]]))
    ax.plot(stand[:, 0], stand[:, 1], color="0.4", lw=3.0)

    def draw(pv: float, ph: float, alpha: float, rotors: bool) -> None:
        ic, jc, kc = arm_frame(pv, ph)
        ends = _project(np.array([-ic, ic]))
        if not rotors:
            ax.plot(ends[:, 0], ends[:, 1], color="tab:green", lw=2.0, ls="--", alpha=alpha)
            return
        ax.plot(ends[:, 0], ends[:, 1], color="0.15", lw=4.0, alpha=alpha, solid_capstyle="round")
        for sign, beta, color in ((-1.0, beta_a, "tab:blue"), (1.0, beta_b, "tab:red")):
            axis = math.cos(beta) * kc - math.sin(beta) * jc
            # two unit vectors spanning the disc: the arm and axis x arm
            u = ic
            v = np.cross(axis, ic)
            centre = sign * ic + 0.12 * axis
            disc = centre + 0.35 * (np.outer(np.cos(th), u) + np.outer(np.sin(th), v))
            d2 = _project(disc)
            ax.fill(d2[:, 0], d2[:, 1], color=color, alpha=0.35 * alpha)
            ax.plot(d2[:, 0], d2[:, 1], color=color, lw=1.5, alpha=alpha)
            shaft = _project(np.array([sign * ic, centre + 0.25 * axis]))
            ax.plot(shaft[:, 0], shaft[:, 1], color=color, lw=2.0, alpha=alpha)

    if reference is not None:
        draw(float(reference[0]), float(reference[1]), 0.6, False)
    draw(float(phi_v), float(phi_h), 1.0, True)
    pivot = _project(np.zeros((1, 3)))
    ax.plot(pivot[:, 0], pivot[:, 1], "o", color="0.2", ms=6)
    if label:
        ax.text(
            0.02,
            0.97,
            label,
            transform=ax.transAxes,
            va="top",
            ha="left",
            family="monospace",
            fontsize=9,
        )
    canvas.draw()  # type: ignore[no-untyped-call]
    rgba = np.asarray(canvas.buffer_rgba())  # type: ignore[no-untyped-call]
    return np.ascontiguousarray(rgba[:, :, :3], dtype=np.uint8)
