"""The Gymnasium environment drrs/DRRS-v0."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

import drrs
from drrs.effects import RigEffects, preset_effects
from drrs.model import theta2
from drrs.sampled import SampledController, angle_error_bound, simulate_sampled

gymnasium = pytest.importorskip("gymnasium")
envs = pytest.importorskip("drrs.envs")
from gymnasium.utils.env_checker import check_env  # noqa: E402

DRRSEnv = envs.DRRSEnv


def test_make_through_gymnasium_without_importing_drrs_envs():
    code = (
        "import sys, gymnasium, numpy as np\n"
        "assert 'drrs.envs' not in sys.modules\n"
        "env = gymnasium.make('drrs.envs:drrs/DRRS-v0', rate=50.0)\n"
        "obs, info = env.reset(seed=0)\n"
        "obs, r, te, tr, info = env.step(np.zeros(2))\n"
        "env2 = gymnasium.make('drrs/DRRS-v0')\n"
        "print(type(env.unwrapped).__name__, env.spec.id, obs.shape, env2.unwrapped.rate)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["DRRSEnv", "drrs/DRRS-v0", "(4,)", "100.0"]


def test_registered_on_import():
    assert envs.ENV_ID in gymnasium.registry
    env = gymnasium.make("drrs/DRRS-v0", params="quanser_aero2", effects="quanser_aero2")
    assert isinstance(env.unwrapped, DRRSEnv)
    assert env.unwrapped.rotor_limit == 270.0


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"render_mode": "rgb_array", "observe_rates": True, "plant": "paper"},
        {"randomize": True, "command": "random_step"},
        {
            "randomize": True,
            "command": "random_step",
            "effects": "quanser_aero2",
            "observe_rates": True,
        },
    ],
)
def test_check_env(kwargs):
    env = gymnasium.make("drrs/DRRS-v0", **kwargs)
    check_env(env.unwrapped)


def test_spaces_reward_and_action_scaling():
    p = drrs.preset("paper")
    env = DRRSEnv(p, rate=50.0, tracking_weight=2.0, effort_weight=0.5, observe_rates=True)
    assert env.action_space.shape == (2,)
    assert env.observation_space.shape == (6,)
    lim = math.sqrt(50.0 / np.linalg.svd(theta2(p), compute_uv=False)[-1])
    assert env.rotor_limit == pytest.approx(lim, rel=1e-15)
    obs, info = env.reset(seed=0)
    np.testing.assert_array_equal(obs, [0, 0, 0, 0, math.pi / 4, -math.pi / 3])
    a = np.array([0.3, -1.7])  # clipped to [0.3, -1]
    obs, reward, term, trunc, info = env.step(a)
    np.testing.assert_allclose(info["w_cmd"], [0.3 * lim, -lim], rtol=1e-15)
    np.testing.assert_array_equal(obs[:4], info["x"])
    e = np.array([math.pi / 4, -math.pi / 3]) - info["x"][:2]
    assert reward == pytest.approx(-(2.0 * e @ e + 0.5 * (0.09 + 1.0)), rel=1e-14)
    assert info["t"] == pytest.approx(0.02)
    assert not term
    assert not trunc


def test_truncation_and_termination():
    env = DRRSEnv(rate=100.0, time_limit=0.05)
    env.reset(seed=0)
    flags = [env.step(np.zeros(2))[3] for _ in range(5)]
    assert flags == [False, False, False, False, True]
    with pytest.raises(drrs.ConfigError):
        env.step(np.zeros(2))
    env = DRRSEnv(rate=100.0)
    env.reset(seed=0, options={"x0": [1.3, 0.0, 5.0, 0.0]})
    for _ in range(10):
        _obs, _reward, term, trunc, info = env.step(np.zeros(2))
        if term:
            break
    assert term
    assert not trunc
    assert info["status"] == "phi_v_limit"
    assert info["x"][0] >= math.radians(80.0)


def test_input_delay_is_a_queue_of_commands():
    env = DRRSEnv(effects=RigEffects(input_delay=2, rotor_limit=5.0), rate=100.0)
    env.reset(seed=0)
    speeds = [env.step(np.array([1.0, -0.5]))[4]["rotor_speed"] for _ in range(3)]
    np.testing.assert_array_equal(speeds[0], [0, 0])
    np.testing.assert_array_equal(speeds[1], [0, 0])
    np.testing.assert_array_equal(speeds[2], [5.0, -2.5])


def test_seeded_determinism():
    kw = {
        "randomize": True,
        "command": "random_step",
        "effects": RigEffects(noise_std=1e-3, encoder_counts=4096),
    }

    def run(seed):
        env = DRRSEnv(**kw)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        rng = np.random.default_rng(99)
        for _ in range(20):
            obs, _r, term, _tr, _i = env.step(rng.uniform(-0.2, 0.2, 2))
            out.append(obs)
            if term:
                break
        return np.array(out), env.params

    a, pa = run(5)
    b, pb = run(5)
    c, pc = run(6)
    np.testing.assert_array_equal(a, b)
    assert pa == pb
    assert pa != pc
    assert not np.array_equal(a, c)
    # later resets without a seed continue the same streams
    env1, env2 = DRRSEnv(**kw), DRRSEnv(**kw)
    env1.reset(seed=1)
    env2.reset(seed=1)
    np.testing.assert_array_equal(env1.reset()[0], env2.reset()[0])
    assert env1.params == env2.params


def test_render_rgb_array():
    env = DRRSEnv(render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.array([1.0, 0.5]))
    img = env.render()
    assert img.shape == (360, 480, 3)
    assert img.dtype == np.uint8
    assert img.min() < 100
    assert img.max() == 255
    assert DRRSEnv().render() is None


@pytest.mark.parametrize("kind", ["sync", "async"])
def test_vector_envs(kind):
    fns = [lambda: DRRSEnv(rate=50.0, effects=RigEffects(noise_std=1e-3)) for _ in range(2)]
    vec_cls = gymnasium.vector.SyncVectorEnv if kind == "sync" else gymnasium.vector.AsyncVectorEnv
    vec = vec_cls(fns)
    try:
        obs, _info = vec.reset(seed=[3, 4])
        assert obs.shape == (2, 4)
        for _ in range(5):
            obs, rew, _term, _trunc, _info = vec.step(np.full((2, 2), 0.3))
        assert obs.shape == (2, 4)
        assert rew.shape == (2,)
        assert np.all(np.isfinite(obs))
        assert not np.array_equal(obs[0], obs[1])  # different noise seeds
    finally:
        vec.close()


def _run_env_with_sampled_controller(params, effects, controller, rate, seed, n, plant="gimbal"):
    """Step the env with a SampledController built exactly as simulate_sampled builds it."""
    env = DRRSEnv(params, plant=plant, effects=effects, rate=rate, command=drrs.Step([0.3, 0.5]))
    ctrl = drrs.make_controller(controller, params, plant=plant)
    eff = env.effects
    sc = SampledController(
        ctrl,
        env.command,
        rate=rate,
        rotor_limit=eff.rotor_limit,
        actuator_lag=eff.rotor_lag,
        input_delay=eff.input_delay,
        angle_error=angle_error_bound(eff),
        engine="reference",
    )
    obs, info = env.reset(seed=seed)
    st = sc.init(obs[:2])
    xs, cmds = [info["x"]], []
    for k in range(n):
        w_cmd, st = sc.step(k / rate, obs[:2], st)
        cmds.append(w_cmd)
        obs, _r, term, _tr, info = env.step(w_cmd / env.rotor_limit)
        assert not term
        xs.append(info["x"])
    return np.array(xs), np.array(cmds), env


@pytest.mark.parametrize(
    ("preset", "effects", "controller", "plant", "tol"),
    [
        ("quanser_aero2", "quanser_aero2", "robust", "gimbal", 1e-12),
        ("paper", None, "oracle", "gimbal", 1e-12),
        ("quanser_aero2", "quanser_aero2", "oracle", "paper", 1e-12),
        # The action is w_cmd / rotor_limit, scaled back in the env: a few of
        # the 1000 round trips are off by one ulp, and robust's identification
        # of the ideal, noise-free plant amplifies that to about 2e-10 rad.
        ("paper", None, "robust", "gimbal", 1e-8),
    ],
)
def test_sampled_controller_in_env_reproduces_simulate_sampled(
    preset, effects, controller, plant, tol
):
    p = drrs.preset(preset)
    eff = preset_effects(effects) if effects else RigEffects()
    rate, duration, seed = 250.0, 2.0, 11
    n = round(duration * rate)
    xs, cmds, env = _run_env_with_sampled_controller(p, eff, controller, rate, seed, n, plant)
    if effects is None:
        # simulate_sampled has no rotor limit here: the env's default must not bind
        assert np.max(np.abs(cmds)) < env.rotor_limit
    res = simulate_sampled(
        p,
        controller=controller,
        command=drrs.Step([0.3, 0.5]),
        duration=duration,
        rate=rate,
        effects=eff,
        seed=seed,
        engine="reference",
        plant=plant,
    )
    assert res.status == "ok"
    assert res.x.shape == xs.shape
    err = float(np.max(np.abs(res.x - xs)))
    assert err < tol, err
    np.testing.assert_allclose(res.meta["w_cmd"][:-1], cmds, rtol=0, atol=1e3 * tol)
    assert np.max(np.abs(xs[:, :2])) > 0.05  # the arm moved


def test_policy_helper_matches_the_explicit_loop():
    p = drrs.preset("quanser_aero2")
    eff = preset_effects("quanser_aero2")
    xs, _cmds, _env = _run_env_with_sampled_controller(p, eff, "oracle", 250.0, 2, 100)
    env = DRRSEnv(p, effects=eff, rate=250.0, command=drrs.Step([0.3, 0.5]))
    policy = envs.SampledControllerPolicy("oracle", engine="reference")
    obs, info = env.reset(seed=2)
    policy.reset(env, obs)
    out = [info["x"]]
    for _ in range(100):
        obs, _r, _te, _tr, info = env.step(policy(obs))
        out.append(info["x"])
    np.testing.assert_array_equal(np.array(out), xs)
