r"""Figures of runs, each a function of results.

Response figures (:func:`plot_response`) have panels of the angles ``phi_v``
and ``phi_h`` against the command (dashed), of the tracking error ``r - y``
(on a symmetric-log axis, so that a 0.03 rad steady error shows beside a
1 rad transient), and of the rotor speeds ``w_a, w_b`` (on a symmetric-log
axis when the traces span more than a decade). Estimate figures
(:func:`plot_estimates`) have one panel per entry of the estimate
:math:`\hat\Theta_i`, ``i = 1..6`` (``Theta = [Theta1 (2), Theta2 row by row
(4)]``), the true value dotted. :func:`plot_run` draws every panel of one run
read from a file (``drrs plot``), :func:`plot_comparison` several controllers
on the same command, and :func:`plot_montecarlo` the success map of a
Monte-Carlo study.

Titles name the controller (from the results) and, when given the ``plant``
keyword, the plant model.
"""

from drrs.montecarlo.report import failure_reason, plant_failure_reason
from drrs.plots.runs import (
    plot_comparison,
    plot_estimates,
    plot_plant_overlay,
    plot_response,
    plot_run,
)
from drrs.plots.study import FAILURE_STYLES, plot_montecarlo
from drrs.plots.style import (
    FIGURE_NOTES,
    FORMATS,
    SWEEP_NOTE,
    THETA_LABELS,
    THETA_UNITS,
    describe_title,
    figure_note,
    rotor_scale_for,
    save,
)

__all__ = [
    "FAILURE_STYLES",
    "FIGURE_NOTES",
    "FORMATS",
    "SWEEP_NOTE",
    "THETA_LABELS",
    "THETA_UNITS",
    "describe_title",
    "failure_reason",
    "figure_note",
    "plant_failure_reason",
    "plot_comparison",
    "plot_estimates",
    "plot_montecarlo",
    "plot_plant_overlay",
    "plot_response",
    "plot_run",
    "rotor_scale_for",
    "save",
]
