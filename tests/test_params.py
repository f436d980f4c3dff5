import dataclasses
import math

import numpy as np
import pytest

import drrs
from drrs.errors import ParameterError
from drrs.params import with_overrides


def test_table1_preset():
    p = drrs.preset("paper")
    assert (p.J1, p.J2, p.J3) == (6.25e-4, 0.02, 0.02)
    assert (p.kf, p.ktau, p.ell) == (4e-3, 7.5e-4, 1.0)
    assert p.beta_a == pytest.approx(math.pi / 4)
    assert p.beta_b == pytest.approx(-math.pi / 4)


def test_theta_true_of_table1_by_hand():
    # Theta1 = [(J1-J3)/J2, (J2-J1)/J3] = [-(0.02-6.25e-4)/0.02, ...] = [-0.96875, 0.96875]
    # Theta2 entries: (kf l cos45 - ktau sin45)/J = (4e-3 - 7.5e-4) / sqrt(2) / 0.02, and
    # (kf l sin45 + ktau cos45)/J = (4e-3 + 7.5e-4) / sqrt(2) / 0.02 (signs per the paper).
    d = (4e-3 - 7.5e-4) / math.sqrt(2) / 0.02
    s = (4e-3 + 7.5e-4) / math.sqrt(2) / 0.02
    expected = [-0.96875, 0.96875, d, -s, s, d]
    table1 = drrs.preset("paper")
    np.testing.assert_allclose(drrs.theta_true(table1, "paper"), expected, rtol=1e-12)
    # the six-digit values of the paper's Table 1
    np.testing.assert_allclose(
        drrs.theta_true(table1, "paper"),
        [-0.96875, 0.96875, 0.114905, -0.167938, 0.167938, 0.114905],
        atol=5e-7,
    )
    # the gimbal's [theta_v, rho, Theta2]: theta_v is the paper's Theta1_1,
    # rho = J1/J3 = 6.25e-4/0.02 = 0.03125, Theta2 is the same; the default plant
    np.testing.assert_allclose(
        drrs.theta_true(table1), [-0.96875, 0.03125, d, -s, s, d], rtol=1e-12
    )
    np.testing.assert_array_equal(drrs.theta_true(table1), drrs.theta_true(table1, "gimbal"))


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"J1": -1.0}, "J1=-1.0 must be positive"),
        ({"kf": 0.0}, "kf=0.0 must be positive"),
        ({"ell": float("nan")}, "ell=nan is not finite"),
        ({"ktau": float("inf")}, "not finite"),
        ({"J1": 0.05}, "triangle inequality"),
        ({"beta_a": 0.3, "beta_b": 0.3}, "singular rotor geometry"),
        ({"beta_a": 0.3, "beta_b": 0.3 + math.pi}, "singular rotor geometry"),
        ({"J2": "heavy"}, "is not a number"),
    ],
)
def test_invalid_parameters_are_refused(change, match):
    with pytest.raises(ParameterError, match=match):
        dataclasses.replace(drrs.preset("paper"), **change)


def test_triangle_limit_is_admitted():
    # a planar body: J3 = J1 + J2 exactly is physical
    drrs.PlantParams(J1=0.01, J2=0.02, J3=0.03, kf=1, ktau=1, ell=1, beta_a=0, beta_b=1)


def test_frozen_and_overrides():
    p = drrs.preset("paper")
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.J1 = 1.0  # type: ignore[misc]
    with pytest.raises(ParameterError, match="unknown parameter 'mass'"):
        with_overrides(p, {"mass": 1.0})
    assert with_overrides(p, {"kf": 1e-3}).kf == 1e-3
    with pytest.raises(ParameterError, match="unknown preset"):
        drrs.preset("nope")
