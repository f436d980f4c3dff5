"""The state layouts and packed vectors of drrs.layout agree with the classes that use them."""

from __future__ import annotations

import numpy as np
import pytest

import drrs
from drrs import layout as L
from drrs.control.designs import OracleController, PaperController
from drrs.control.robust import RobustController
from drrs.estimation.finite_time import FiniteTimeEstimator
from drrs.estimation.least_squares import LeastSquaresEstimator
from drrs.fast.kinds import kind_of


def test_offsets_by_hand():
    # robust: x (4), q (2), run, meas, loga, pose (4), age, base (4) -> the estimator
    # starts at 18; inside it z1 (2), z2 (2), phif (6), xibar (6), phibar (18),
    # energy (2) -> theta at 36
    assert L.ROBUST_Y.start("est") == 18
    assert L.ROBUST_Y.slice("est.theta") == slice(54, 60)
    assert L.ROBUST_Y.slice("est.anchor") == slice(60, 66)
    assert L.ROBUST_Y.size == 66
    # paper: x (4), q (2), z1, z2 (2 + 2), Phi_f (12), xibar (6), Phibar (36) -> theta at 64
    assert L.PAPER_Y.slice("est.theta") == slice(64, 70)
    assert L.PAPER_Y.size == 70
    assert L.ORACLE_Y.size == 6
    assert L.ROBUST_Z.slice("pose") == slice(5, 9)
    assert L.ROBUST_Z.slice("base") == slice(10, 14)


def test_pack_refuses_missing_and_unknown_names():
    values = dict.fromkeys(L.PAPER_GAINS.names(), 1.0)
    assert L.PAPER_GAINS.pack(values).tolist() == [1.0] * 6
    with pytest.raises(KeyError, match="missing fields \\['a2'\\]"):
        L.PAPER_GAINS.pack({k: v for k, v in values.items() if k != "a2"})
    with pytest.raises(KeyError, match="unknown fields \\['a3'\\]"):
        L.PAPER_GAINS.pack({**values, "a3": 1.0})
    with pytest.raises(KeyError, match=r"no field 'est\.thet'"):
        L.ROBUST_Y.slice("est.thet")
    with pytest.raises(ValueError, match="repeated"):
        L.Layout(("a", 1), ("a", 2))


def test_pack_puts_each_value_at_its_name():
    g = L.PAPER_GAINS.pack({"gamma": 1.0, "lam": 2.0, "c1": 3.0, "c2": 4.0, "a1": 5.0, "a2": 6.0})
    assert [g[L.PAPER_GAINS.start(n)] for n in ("gamma", "a2")] == [1.0, 6.0]
    assert L.PAPER_GAINS.unpack(g)["c2"].tolist() == [4.0]


def test_pack_fills_a_field_from_a_scalar_of_any_kind():
    lay = L.Layout(("a", 1), ("b", 3), ("c", 2))
    for b in (2, 2.0, np.float64(2.0), True):
        v = lay.pack({"a": 1, "b": b, "c": [5.0, 6.0]})
        assert v.tolist() == [1.0, float(b), float(b), float(b), 5.0, 6.0]
    with pytest.raises(ValueError, match="field 'c' takes 2 values, got 3"):
        lay.pack({"a": 1.0, "b": 2.0, "c": [1.0, 2.0, 3.0]})


@pytest.mark.parametrize(
    ("ctrl", "z_layout"),
    [
        (OracleController(drrs.preset("paper")), L.ORACLE_Z),
        (PaperController(), L.PAPER_Z),
        (RobustController(), L.ROBUST_Z),
    ],
    ids=["oracle", "paper", "robust"],
)
def test_controller_states_have_their_layout(ctrl, z_layout):
    x0 = np.array([0.1, -0.2, 0.3, 0.4])
    z = ctrl.init(x0, drrs.Step([0.2, 0.3]))
    assert z.size == z_layout.size == ctrl.linear_rates().size
    spec = ctrl.kernel()
    assert kind_of(spec.kind).layout.size == 4 + z.size
    if "est.theta" in z_layout.names(nested=True):
        # theta_hat reads the field the layout names (and the kernels read)
        z[z_layout.slice("est.theta")] = [0.5, 0.25, 1.0, 0.0, 0.0, 1.0]
        np.testing.assert_array_equal(ctrl.theta_hat(z), [0.5, 0.25, 1.0, 0.0, 0.0, 1.0])
    if "pose" in z_layout.names():
        np.testing.assert_array_equal(z[z_layout.slice("pose")], x0)  # the starting state
        np.testing.assert_array_equal(z[z_layout.slice("base")], x0)  # where a baseline starts


def test_estimator_sizes():
    assert FiniteTimeEstimator().linear_rates().size == L.FINITE_TIME.size
    assert LeastSquaresEstimator().linear_rates().size == L.LEAST_SQUARES.size


def test_kernel_offsets_are_the_layouts():
    from drrs.control import supervisor
    from drrs.effects import RigEffects, dynamics, packed_effects
    from drrs.estimation import finite_time, regression

    assert L.ROBUST_Y.start("est.theta") == regression.THETA
    assert L.ROBUST_GAINS.size == supervisor.N_GAINS
    assert L.PAPER_Y.start("est.theta") == finite_time.P_THETA
    # the effects' array holds each effect where the plant kernels read it
    p = drrs.preset("paper")
    e = packed_effects(RigEffects(viscous_v=0.5, rotor_lag=0.2, rotor_limit=300.0), p, "paper")
    assert e.size == dynamics.N_EFFECTS
    assert e[dynamics.E_VISCOUS_V] == 0.5
    assert e[dynamics.E_LAG] == 0.2
    assert e[dynamics.E_LIMIT] == 300.0
    assert e[dynamics.E_INV_J2] == 1.0 / p.J2
    assert e[dynamics.E_PLANT] == L.STRUCTURE_CODES["paper"]


def test_robust_kernel_description_packs_every_setting():
    c = RobustController(frequency=7.0, t_hold=0.2)
    g = L.ROBUST_GAINS.unpack(c.kernel().gains)
    assert g["frequency"].item() == 7.0
    assert g["t_hold"].item() == 0.2
    assert g["log_a_max"].item() == pytest.approx(np.log(c.a_max))


def test_subclasses_are_not_described_by_their_parent():
    class Tweaked(RobustController):
        pass

    from drrs.fast.engine import fast_supported

    assert Tweaked().kernel() is None
    assert fast_supported(Tweaked(), drrs.Step([0.0, 0.0])) is False
