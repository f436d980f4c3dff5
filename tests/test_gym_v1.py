"""The Gymnasium environments drrs/DRRS-*-v1 (DRRSEnvV1) and every registered drrs env."""

from __future__ import annotations

import math

import numpy as np
import pytest

import drrs
from drrs.montecarlo import sample_plant

gymnasium = pytest.importorskip("gymnasium")
envs = pytest.importorskip("drrs.envs")
from gymnasium.utils.env_checker import check_env  # noqa: E402

DRRSEnvV1 = envs.DRRSEnvV1
DRRS_IDS = sorted(k for k in gymnasium.registry if k.startswith("drrs/"))
V1_IDS = sorted(envs.V1_ENVS)


def test_the_variants_are_registered():
    assert set(V1_IDS) <= set(DRRS_IDS)
    assert "drrs/DRRS-v0" in DRRS_IDS
    for env_id in V1_IDS:
        spec = gymnasium.spec(env_id)
        assert spec.max_episode_steps == 2000  # 20 s at 100 Hz
        env = gymnasium.make(env_id)
        assert isinstance(env.unwrapped, DRRSEnvV1)
        assert env.unwrapped.max_steps == spec.max_episode_steps
    aero = gymnasium.make("drrs/DRRS-Aero2-v1").unwrapped
    assert aero.nominal_params == drrs.preset("quanser_aero2")
    assert aero.effects == drrs.effects.preset_effects("quanser_aero2")
    assert gymnasium.make("drrs/DRRS-Random-v1").unwrapped.randomize
    assert gymnasium.make("drrs/DRRS-Paper-v1").unwrapped.nominal_params == drrs.preset("paper")


@pytest.mark.parametrize("env_id", DRRS_IDS)
def test_check_env_on_every_registered_env(env_id):
    env = gymnasium.make(env_id)
    check_env(env.unwrapped)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"observe_rates": False},
        {"observe_rotors": False, "render_mode": "rgb_array", "plant": "paper"},
        {"observe_rates": False, "observe_rotors": False, "command": drrs.Step()},
    ],
)
def test_check_env_with_options(kwargs):
    check_env(gymnasium.make("drrs/DRRS-Paper-v1", **kwargs).unwrapped)


def test_spaces_and_observation_layout():
    env = DRRSEnvV1(command=drrs.Step([0.3, 3.0]), rate=50.0)
    assert env.action_space.dtype == np.float32
    assert env.observation_space.dtype == np.float32
    high = env.observation_space.high
    np.testing.assert_array_equal(high, np.float32([math.pi, math.pi, math.pi / 2, 50, 50, 1, 1]))
    np.testing.assert_array_equal(env.observation_space.low, -high)
    assert DRRSEnvV1(observe_rates=False).observation_space.shape == (5,)
    assert DRRSEnvV1(observe_rotors=False).observation_space.shape == (5,)
    assert DRRSEnvV1(observe_rates=False, observe_rotors=False).observation_space.shape == (3,)
    obs, info = env.reset(seed=0, options={"x0": [0.1, 2 * math.pi, 0.5, -0.25]})
    assert obs.dtype == np.float32
    assert info["reason"] == "ok"
    # the yaw error is wrapped: a whole turn of yaw is no error
    np.testing.assert_allclose(obs, [0.2, 3.0, 0.1, 0.5, -0.25, 0, 0], rtol=0, atol=1e-6)
    obs, _r, _te, _tr, info = env.step(np.float32([0.5, -0.25]))
    x = info["x"]
    e_h = 3.0 - x[1] + 2 * math.pi
    assert abs(e_h) < math.pi
    expected = [0.3 - x[0], e_h, x[0], x[2], x[3], *(info["rotor_speed"] / env.rotor_limit)]
    np.testing.assert_allclose(obs, np.float32(expected), rtol=0, atol=1e-6)


def test_wrap_angle():
    w = envs.wrap_angle(np.array([0.0, math.pi, -math.pi, 1.5 * math.pi, -7.0, 4 * math.pi]))
    np.testing.assert_allclose(w, [0.0, math.pi, math.pi, -0.5 * math.pi, -7 + 2 * math.pi, 0.0])
    assert np.all((w > -math.pi) & (w <= math.pi))


def test_reward_is_the_capped_cost_per_unit_time():
    env = DRRSEnvV1(rate=50.0, command=drrs.Step([0.3, -3.0]), tracking_weight=2.0,
                    effort_weight=0.5)  # fmt: skip
    env.reset(seed=0)
    a = np.array([0.3, -1.7])  # clipped to [0.3, -1]
    _obs, reward, _te, _tr, info = env.step(a)
    x = info["x"]
    e = np.array([0.3 - x[0], envs.wrap_angle(-3.0 - x[1])])
    cost = 2.0 * e @ e + 0.5 * (0.09 + 1.0)
    assert info["cost"] == pytest.approx(cost, rel=1e-14)
    assert reward == pytest.approx(-0.02 * cost, rel=1e-14)
    capped = DRRSEnvV1(rate=50.0, command=drrs.Step([0.3, -3.0]), tracking_weight=100.0)
    capped.reset(seed=0)
    _obs, reward, _te, _tr, info = capped.step(np.zeros(2))
    assert info["cost"] > 20.0
    assert reward == -0.02 * 20.0


@pytest.mark.parametrize("env_id", V1_IDS)
def test_full_action_terminates_with_a_bounded_reward(env_id):
    env = gymnasium.make(env_id)
    u = env.unwrapped
    bound = u.cost_max * u.time_limit
    obs, _info = env.reset(seed=1)
    total, steps = 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(np.ones(2, dtype=np.float32))
        steps += 1
        total += reward
        assert -bound <= reward <= 0
        if terminated or truncated:
            break
    assert terminated
    assert not truncated
    assert steps < u.max_steps
    assert info["reason"] in ("pitch_limit", "rate_limit")
    assert -bound <= total <= 0
    # the terminal step pays cost_max over the time left: as bad as any full episode
    assert total <= -u.cost_max * (u.time_limit - info["t"])
    assert env.observation_space.contains(obs)


def test_termination_reasons_and_truncation():
    env = DRRSEnvV1(rate=100.0, command=drrs.Step())
    env.reset(seed=0, options={"x0": [1.3, 0.0, 5.0, 0.0]})
    for _ in range(10):
        _obs, reward, term, trunc, info = env.step(np.zeros(2))
        if term:
            break
    assert term
    assert not trunc
    assert info["reason"] == "pitch_limit"
    assert reward == pytest.approx(-0.01 * info["cost"] - 20.0 * (20.0 - info["t"]), rel=1e-12)
    env.reset(seed=0, options={"x0": [0.0, 0.0, 0.0, 49.99]})
    obs, _reward, term, _trunc, info = env.step(np.ones(2))
    assert term
    assert info["reason"] == "rate_limit"
    assert abs(info["x"][3]) > 50.0
    assert obs[4] == np.float32(50.0)  # the terminal observation is clipped to the box
    env = DRRSEnvV1(rate=100.0, time_limit=0.05)
    env.reset(seed=0)
    steps = [env.step(np.zeros(2)) for _ in range(5)]
    assert [s[3] for s in steps] == [False, False, False, False, True]
    assert [s[4]["reason"] for s in steps] == ["ok"] * 4 + ["time_limit"]
    assert not any(s[2] for s in steps)
    with pytest.raises(drrs.ConfigError):
        env.step(np.zeros(2))


def _zero_action_return(rate, **kwargs):
    env = DRRSEnvV1(rate=rate, command=drrs.Step(), time_limit=10.0, **kwargs)
    env.reset(seed=0)
    costs = [env.cost(np.zeros(2))]  # the cost at t = 0
    total = 0.0
    while True:
        _obs, reward, term, trunc, info = env.step(np.zeros(2))
        total += reward
        costs.append(info["cost"])
        assert not term
        if trunc:
            return total, np.array(costs)


@pytest.mark.parametrize(
    "kwargs", [{}, {"params": "quanser_aero2", "effects": "quanser_aero2"}], ids=["paper", "aero2"]
)
def test_the_return_does_not_scale_with_the_rate(kwargs):
    # The return is -sum_k h c(k h), k = 1..N, N h = T: a right Riemann sum of
    # -integral_0^T c dt (no cap reached, no termination), off the integral by
    # at most h TV(c), TV the total variation of c on [0, T]. So
    # |R(50 Hz) - R(500 Hz)| <= (1/50 + 1/500) TV(c). Both rates integrate the
    # plant on the same 1 ms substeps, so c is the same function at both.
    r50, _ = _zero_action_return(50.0, **kwargs)
    r500, c500 = _zero_action_return(500.0, **kwargs)
    tv = float(np.sum(np.abs(np.diff(c500))))
    assert max(c500) < 20.0
    if not kwargs:
        # the ideal plant stays at rest: the cost is |r|^2 at every step
        assert tv == 0.0
        c = (math.pi / 4) ** 2 + (math.pi / 3) ** 2
        assert r50 == pytest.approx(-10.0 * c, rel=1e-12)
    assert abs(r50 - r500) <= (1 / 50 + 1 / 500) * tv + 1e-12 * abs(r500)
    assert r500 == pytest.approx(r50, rel=1e-3)


def _rollout(env, seed, n=30):
    obs, _info = env.reset(seed=seed)
    rng = np.random.default_rng(7)
    out, rewards = [obs], []
    for _ in range(n):
        obs, reward, term, trunc, _info = env.step(rng.uniform(-0.3, 0.3, 2).astype(np.float32))
        assert obs.dtype == np.float32
        assert env.observation_space.contains(obs)
        out.append(obs)
        rewards.append(reward)
        if term or trunc:
            break
    return np.array(out), np.array(rewards)


@pytest.mark.parametrize("env_id", V1_IDS)
def test_seeded_reset_is_deterministic_and_observations_in_the_space(env_id):
    a, ra = _rollout(gymnasium.make(env_id), 5)
    b, rb = _rollout(gymnasium.make(env_id), 5)
    c, _ = _rollout(gymnasium.make(env_id), 6)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(ra, rb)
    assert not np.array_equal(a[:2], c[:2])  # another step command (and plant, noise)


def test_random_variant_draws_the_plant_from_the_seed():
    def plants(seed, n=3):
        env = gymnasium.make("drrs/DRRS-Random-v1")
        env.reset(seed=seed)
        out = [env.unwrapped.params]
        for _ in range(n - 1):
            env.reset()
            out.append(env.unwrapped.params)
        return out

    p5, p5b, p6 = plants(5), plants(5), plants(6)
    assert p5 == p5b
    assert p5[0] != p6[0]
    assert len(set(p5)) == 3  # a new plant every episode
    assert p5[0] != drrs.preset("paper")
    # drawn from the Monte-Carlo distribution: the generator spawned from the seed
    rng = np.random.default_rng(5).spawn(1)[0]
    assert p5[0] == sample_plant(rng)


def test_sampled_controller_policy_on_v1():
    env = gymnasium.make("drrs/DRRS-Aero2-v1", rate=250.0, time_limit=8.0,
                         command=drrs.Step([0.3, 3.5]), max_episode_steps=2000)  # fmt: skip
    policy = envs.SampledControllerPolicy("oracle", engine="reference")
    obs, info = env.reset(seed=0)
    policy.reset(env, obs)
    while True:
        obs, _reward, term, trunc, info = env.step(policy(obs).astype(np.float32))
        assert not term
        if trunc:
            break
    # the yaw reference 3.5 rad is past pi: the policy unwrapped the observed
    # error and the controller tracked the reference itself
    np.testing.assert_allclose(info["x"][:2], [0.3, 3.5], atol=0.05)
