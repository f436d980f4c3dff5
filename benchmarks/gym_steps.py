"""Steps per second of the Gymnasium environments on the Aero 2 with its rig effects.

Steps ``drrs/DRRS-Aero2-v1`` and, as a same-run baseline, ``drrs/DRRS-v0``
built for the same plant and effects (``params="quanser_aero2",
effects="quanser_aero2"``), both through ``gymnasium.make`` (with the
wrappers a user gets) at the same rate, with the same uniformly random
actions, resetting at the end of an episode. The two alternate ``--repeat``
times, so that a change of the machine's load reaches both alike; the
median steps/s of each and their ratio are printed. The first steps (the
kernels' compilation or cache load) are left out.

    .venv/bin/python benchmarks/gym_steps.py [--steps N] [--repeat N] [--rate HZ]
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium
import numpy as np

import _record  # benchmarks/_record.py
import drrs.envs

V1 = "drrs/DRRS-Aero2-v1"
V0 = "drrs/DRRS-v0"


def _make(env_id: str, rate: float) -> gymnasium.Env:
    steps = round(drrs.envs.DEFAULT_TIME_LIMIT * rate)
    if env_id == V0:
        return gymnasium.make(V0, params="quanser_aero2", effects="quanser_aero2", rate=rate)
    return gymnasium.make(env_id, rate=rate, max_episode_steps=steps)


def _steps_per_second(env: gymnasium.Env, actions: np.ndarray, seed: int) -> float:
    env.reset(seed=seed)
    t0 = time.perf_counter()
    for a in actions:
        _obs, _r, terminated, truncated, _info = env.step(a)
        if terminated or truncated:
            env.reset()
    return len(actions) / (time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=5000, help="steps per timed run")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--rate", type=float, default=100.0, help="sample rate [Hz]")
    ap.add_argument("--seed", type=int, default=0)
    _record.add_json_option(ap)
    args = ap.parse_args(argv)
    if args.steps < 1 or args.repeat < 1:
        ap.error("--steps and --repeat must be at least 1")
    envs = {V1: _make(V1, args.rate), V0: _make(V0, args.rate)}
    rng = np.random.default_rng(args.seed)
    # small random commands: most episodes run to the time limit
    actions = {
        V1: rng.uniform(-0.3, 0.3, (args.steps, 2)).astype(np.float32),
        V0: None,
    }
    actions[V0] = actions[V1].astype(np.float64)
    for env_id, env in envs.items():  # warm-up
        _steps_per_second(env, actions[env_id][:50], args.seed)
    runs: dict[str, list[float]] = {V1: [], V0: []}
    for _ in range(args.repeat):
        for env_id, env in envs.items():
            runs[env_id].append(_steps_per_second(env, actions[env_id], args.seed))
    med = {k: statistics.median(v) for k, v in runs.items()}
    ratio = med[V1] / med[V0]
    print(f"Aero 2 with its rig effects, {args.rate:g} Hz, {args.steps} steps x {args.repeat} runs")
    for env_id in (V1, V0):
        lo, hi = min(runs[env_id]), max(runs[env_id])
        print(f"{env_id:22s} {med[env_id]:9.0f} steps/s (median; runs {lo:.0f} to {hi:.0f})")
    print(f"{V1} / {V0}: {ratio:.3f}")
    for env in envs.values():
        env.close()
    _record.write(
        args,
        "gym_steps",
        {"steps_per_second": med, "runs": runs, "ratio_v1_to_v0": ratio},
    )
    return 0


if __name__ == "__main__":
    _record.run(main)
