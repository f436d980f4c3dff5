"""The compiled fast path equals the readable reference path."""

import dataclasses
import functools
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import drrs
from drrs.control.designs import OracleController
from drrs.control.robust import RobustController, check_geometry
from drrs.errors import ConfigError
from drrs.estimation.least_squares import LeastSquaresEstimator
from drrs.fast.engine import fast_supported


@st.composite
def plants(draw):
    j2 = draw(st.floats(0.005, 0.05))
    j3 = j2 * draw(st.floats(0.8, 1.25))
    j1 = draw(st.floats(abs(j3 - j2) + 1e-4, 0.5 * min(j2, j3) + abs(j3 - j2) + 2e-4))
    ba = draw(st.floats(-math.pi, math.pi))
    bb = draw(st.floats(-math.pi, math.pi).filter(lambda b: abs(math.sin(ba - b)) > 0.2))
    return drrs.PlantParams(
        J1=j1,
        J2=j2,
        J3=j3,
        kf=10 ** draw(st.floats(-3.5, -1.5)),
        ktau=10 ** draw(st.floats(-4.5, -2.5)),
        ell=draw(st.floats(0.2, 1.5)),
        beta_a=ba,
        beta_b=bb,
    )


def _assert_same(a, b):
    assert a.status == b.status
    assert a.t.shape == b.t.shape
    np.testing.assert_allclose(a.t, b.t, atol=1e-12)
    np.testing.assert_allclose(a.x[:, :2], b.x[:, :2], atol=1e-9)
    np.testing.assert_allclose(a.theta_hat, b.theta_hat, atol=1e-9)


@settings(max_examples=6, deadline=None)
@given(plants(), st.sampled_from(["paper", "oracle"]), st.booleans())
def test_fast_equals_reference_on_random_plants(p, controller, harmonic):
    cmd = drrs.Harmonic() if harmonic else drrs.Step([0.4, -0.6])
    kw = {"controller": controller, "command": cmd, "duration": 3.0}
    a = drrs.simulate(p, engine="fast", **kw)
    b = drrs.simulate(p, engine="reference", **kw)
    rates = np.max(np.abs(b.x[:, 2:]), axis=1)
    if b.ok and rates.max() <= 10.0:
        _assert_same(a, b)
        np.testing.assert_allclose(a.x, b.x, atol=1e-9)
        np.testing.assert_allclose(a.omega, b.omega, atol=1e-7)
        return
    # A violent or diverging loop (the paper's law nearly fails or fails on
    # some plants; rates above 10 rad/s, steps halved to below a microsecond)
    # amplifies the last-bit differences of the two paths, and a step may then
    # be accepted on one path and halved on the other: the paths agree to 1e-9
    # up to the violent part, and to the integrator's accuracy after it.
    assert a.ok == b.ok
    violent = np.flatnonzero(rates > 10.0)
    n = min(int(violent[0]) if violent.size else b.t.size, a.t.size)
    assert n > 0
    np.testing.assert_allclose(a.t[:n], b.t[:n], atol=1e-12)
    np.testing.assert_allclose(a.x[:n, :2], b.x[:n, :2], atol=1e-9)
    if b.ok:
        assert a.t.shape == b.t.shape
        np.testing.assert_allclose(a.x[:, :2], b.x[:, :2], atol=1e-5)


@pytest.mark.parametrize("controller", ["paper", "oracle"])
def test_fast_equals_reference_on_table1_full_run(controller):
    kw = {
        "controller": controller,
        "command": drrs.Step([math.pi / 4, -math.pi / 3]),
        "duration": 20.0,
    }
    a = drrs.simulate(drrs.preset("paper"), engine="fast", **kw)
    b = drrs.simulate(drrs.preset("paper"), engine="reference", **kw)
    _assert_same(a, b)
    np.testing.assert_allclose(a.table(), b.table(), atol=1e-9)


def test_default_engine_is_fast_where_covered():
    res = drrs.simulate(drrs.preset("paper"), controller="oracle", duration=0.1)
    assert res.meta["engine"] == "fast"
    f = drrs.FunctionCommand(lambda t: [0.1, 0.0])
    res = drrs.simulate(drrs.preset("paper"), controller="oracle", command=f, duration=0.1)
    assert res.meta["engine"] == "fast"  # tabulated
    res = drrs.simulate(drrs.preset("paper"), controller="pid", duration=0.1)
    assert res.meta["engine"] == "fast"  # the baselines' linear-law kernel

    class Tuned(OracleController):  # a subclass may change any method: not covered
        pass

    tuned = Tuned(drrs.preset("paper"))
    res = drrs.simulate(drrs.preset("paper"), controller=tuned, duration=0.1)
    assert res.meta["engine"] == "reference"
    with pytest.raises(ConfigError, match="fast path does not cover"):
        drrs.simulate(drrs.preset("paper"), controller=tuned, duration=0.1, engine="fast")
    with pytest.raises(ConfigError, match="engine"):
        drrs.simulate(drrs.preset("paper"), duration=0.1, engine="gpu")


# --- robust controller ----------------------------------------------------------------------


def _log_uniform(draw, lo, hi):
    return math.exp(draw(st.floats(math.log(lo), math.log(hi))))


@st.composite
def sampled_plants(draw):
    """Plants drawn like :func:`drrs.montecarlo.sample_plant` (unknown geometry and scale)."""
    ba = draw(st.floats(-math.pi, math.pi))
    bb = draw(st.floats(-math.pi, math.pi).filter(lambda b: abs(math.sin(ba - b)) >= 0.25))
    j2 = _log_uniform(draw, 1e-3, 1.0)
    j3 = _log_uniform(draw, 1e-3, 1.0)
    j1 = _log_uniform(draw, max(abs(j2 - j3), 1e-3 * (j2 + j3)), j2 + j3)
    j1 = min(max(j1, abs(j2 - j3) * (1 + 1e-9)), (j2 + j3) * (1 - 1e-9))
    return drrs.PlantParams(
        J1=j1,
        J2=j2,
        J3=j3,
        kf=_log_uniform(draw, 4e-6, 4e-3),
        ktau=_log_uniform(draw, 4e-7, 4e-4),
        ell=_log_uniform(draw, 0.1, 1.0),
        beta_a=ba,
        beta_b=bb,
    )


def _closed_at(res, ctrl):
    """First sample time at which the rotor input is not along ``ctrl``'s excitation."""
    om_in = res.omega * np.abs(res.omega)  # p(w) = w |w|
    z0 = ctrl.init(np.zeros(4), drrs.Step([0.0, 0.0]))
    d = np.array([ctrl.excitation(t, z0) for t in res.t])  # its direction at every sample
    cross = om_in[:, 0] * d[:, 1] - om_in[:, 1] * d[:, 0]
    along = np.sum(om_in * d, axis=1)
    scale = np.hypot(om_in[:, 0], om_in[:, 1]) * np.hypot(d[:, 0], d[:, 1])
    off = (np.abs(cross) > 1e-6 * scale) | (along <= 0.0)
    return float(res.t[np.argmax(off)]) if np.any(off) else math.inf


def _assert_same_robust(a, b):
    """Fast equals reference: same rows and status; values to 1e-9 (relative where scaled)."""
    assert a.meta["engine"] == "fast"
    assert b.meta["engine"] == "reference"
    assert a.status == b.status
    assert a.t.shape == b.t.shape
    assert a.meta["smallest_step"] == b.meta["smallest_step"]
    np.testing.assert_allclose(a.t, b.t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-9)
    # Theta_hat and the rotor speeds carry the plant's scale (decades apart across plants)
    th_scale = float(np.max(np.abs(b.theta_hat)))
    np.testing.assert_allclose(a.theta_hat, b.theta_hat, rtol=0, atol=1e-9 * max(1.0, th_scale))
    om_scale = float(np.max(np.abs(b.omega)))
    np.testing.assert_allclose(a.omega, b.omega, rtol=0, atol=1e-9 * max(1.0, om_scale))


def _robust_pair(p, command, duration, controller="robust"):
    kw = {"controller": controller, "command": command, "duration": duration, "dt": 5e-3}
    return drrs.simulate(p, engine="fast", **kw), drrs.simulate(p, engine="reference", **kw)


ROBUST_HARD = [(0.0, math.pi / 2), (-math.pi / 4, math.pi / 4), (3 * math.pi / 4, math.pi / 4)]


@pytest.mark.parametrize("harmonic", [False, True])
@pytest.mark.parametrize("beta", [None, *ROBUST_HARD])
def test_fast_equals_reference_robust(beta, harmonic):
    p = drrs.preset("paper")
    if beta is not None:
        p = dataclasses.replace(p, beta_a=beta[0], beta_b=beta[1])
    cmd = drrs.Harmonic() if harmonic else drrs.Step([math.pi / 4, -math.pi / 3])
    a, b = _robust_pair(p, cmd, 2.0)
    _assert_same_robust(a, b)
    assert a.ok
    assert _closed_at(b, RobustController()) < 1.0  # the runs cross the switch


def test_fast_equals_reference_robust_full_run():
    a, b = _robust_pair(drrs.preset("paper"), drrs.Step([math.pi / 4, -math.pi / 3]), 20.0)
    _assert_same_robust(a, b)
    np.testing.assert_allclose(a.table(), b.table(), rtol=0, atol=1e-9)


@settings(max_examples=5, deadline=None)
@given(sampled_plants(), st.booleans(), st.floats(-math.pi / 4, math.pi / 4))
def test_fast_equals_reference_robust_on_sampled_plants(p, harmonic, r_v):
    cmd = drrs.Harmonic() if harmonic else drrs.Step([r_v, -0.5 * r_v])
    check_geometry(p)  # |sin(beta_a - beta_b)| >= 0.25 is within the controller's assumption
    a, b = _robust_pair(p, cmd, 2.5)
    _assert_same_robust(a, b)
    if b.ok:
        assert _closed_at(b, RobustController()) < 1.5


@pytest.mark.parametrize(
    "ctrl",
    [
        # every setting off its default: checks the packing of the gains
        RobustController(
            estimator=LeastSquaresEstimator(
                gamma=30.0, lam=0.5, kappa=250.0, eps1=2e-4, info_min=2e-2, delta=2e-3
            ),
            a_start=2e-2,
            a_max=1e8,
            rho=100.0,
            frequency=25.0,
            rate_measurable=6e-3,
            angle_safe=0.08,
            t_hold=0.05,
            settle_tol=2e-2,
            q_weight=20.0,
        ),
        # the dead zone on closed-loop learning (the sampled-loop settings of the
        # identification, with the paper's outer loop: the rig law is reference-only)
        dataclasses.replace(
            RobustController().for_sampled_loop(rate_noise=2e-3, actuator_lag=0.02, latency=5e-3),
            lag=0.0,
            integral_tracking=False,
            disturbance_bandwidth=0.0,
        ),
    ],
    ids=["settings", "dead-zone"],
)
@pytest.mark.parametrize("harmonic", [False, True])
def test_fast_equals_reference_robust_settings(ctrl, harmonic):
    assert fast_supported(ctrl, drrs.Step([0.0, 0.0]))
    cmd = drrs.Harmonic() if harmonic else drrs.Step([0.5, -0.7])
    a, b = _robust_pair(drrs.preset("paper"), cmd, 3.0, controller=ctrl)
    _assert_same_robust(a, b)
    assert a.ok
    assert _closed_at(b, ctrl) < 2.0


@pytest.mark.parametrize("harmonic", [False, True])
def test_fast_equals_reference_robust_at_the_monte_carlo_step_settings(harmonic):
    # the study's coarse base step and looser halving tolerances, both engines
    from drrs.montecarlo import DEFAULT_DT, STEP_ATOL, STEP_RTOL, sample_draws

    d = sample_draws(3, 2)[2]
    command = drrs.Harmonic() if harmonic else drrs.Step(d.step)
    kw = {
        "controller": "robust",
        "command": command,
        "duration": 6.0,
        "dt": DEFAULT_DT,
        "output_dt": 2 * DEFAULT_DT,
        "atol": STEP_ATOL,
        "rtol": STEP_RTOL,
    }
    a = drrs.simulate(d.params, engine="fast", **kw)
    b = drrs.simulate(d.params, engine="reference", **kw)
    _assert_same_robust(a, b)
    assert a.meta["atol"] == b.meta["atol"] == STEP_ATOL
    assert a.meta["smallest_step"] == b.meta["smallest_step"]
    if harmonic:
        assert a.meta["smallest_step"] < DEFAULT_DT  # the halving did act


@pytest.mark.parametrize("bad", [0.0, -1e-6, math.nan, math.inf])
def test_step_tolerances_are_validated(bad):
    for name in ("atol", "rtol"):
        with pytest.raises(ConfigError, match=name):
            drrs.simulate(drrs.preset("paper"), controller="oracle", duration=0.1, **{name: bad})


def test_kernel_cache_is_keyed_on_every_kernel_module(tmp_path, monkeypatch):
    """Editing any kernel module clears numba's cached kernels of all of them (numba
    alone would keep a caller's cache after a callee changed)."""
    from numba.core import config

    from drrs import fast

    monkeypatch.setattr(config, "CACHE_DIR", "")  # the modules' own __pycache__ folders

    here = tmp_path / "fast"
    here.mkdir()
    for name in fast.KERNEL_MODULES:
        (here / name).parent.mkdir(parents=True, exist_ok=True)
        (here / name).write_text(f"# {name}\n")
    assert (tmp_path / "layout.py").exists()  # the layouts sit beside the package
    cache = here / "__pycache__"
    cache.mkdir()
    (cache / "kernels.run-1.py311.nbi").write_text("index")
    refresh = functools.partial(fast._refresh_cache, here, cache)
    assert refresh()  # no stamp yet: cleared, stamped
    assert not list(cache.glob("*.nbi"))
    (cache / "kernels.run-1.py311.nbi").write_text("index")
    assert not refresh()  # unchanged sources: cache kept
    assert list(cache.glob("*.nbi"))
    (tmp_path / "control" / "supervisor.py").write_text("# edited\n")
    assert refresh()  # a callee in a concept module changed: the caller's cache goes too
    assert not list(cache.glob("*.nbi"))
    (cache / "kernels.run-1.py311.nbi").write_text("index")
    (tmp_path / "layout.py").write_text("# offsets moved\n")
    assert refresh()  # the compiled-in offsets changed: cleared
    assert not list(cache.glob("*.nbi"))
    (cache / "kernels.run-1.py311.nbi").write_text("index")
    (tmp_path / "estimation" / "regression.py").write_text("TORQUE_RIDGE = 1e-8\n")
    assert refresh()  # a compiled-in constant of the estimator changed
    assert not list(cache.glob("*.nbi"))
    # a kernel beside its concept (drrs.control) is cached in its own folder: cleared too
    control_cache = tmp_path / "control" / "__pycache__"
    control_cache.mkdir(exist_ok=True)  # numba may have made it, finding where it caches
    (control_cache / "iol.iol-1.py311.nbi").write_text("index")
    (cache / "kernels.run-1.py311.nbi").write_text("index")
    (tmp_path / "layout.py").write_text("# the structures' codes moved\n")
    assert refresh()
    assert not list(cache.glob("*.nbi"))
    assert not list(control_cache.glob("*.nbi"))


def test_kernel_cache_is_refreshed_where_numba_keeps_it(tmp_path, monkeypatch):
    """With ``NUMBA_CACHE_DIR`` numba caches the kernels outside the package, in
    ``<dir>/fast_<hash of the package folder>``: that is the folder refreshed."""
    import numba

    from drrs import fast

    here = Path(fast.__file__).parent
    assert fast.numba_cache_dir(here) == here / "__pycache__" or numba.config.CACHE_DIR
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path / "numba"))
    where = fast.numba_cache_dir(here)
    assert where.parent == tmp_path / "numba"
    assert where.name.startswith("fast_")
    where.mkdir(parents=True, exist_ok=True)
    (where / "kernels.run-1.py311.nbi").write_text("index")
    assert fast._refresh_cache(here)  # no stamp in that folder yet: cleared, stamped
    assert not list(where.glob("*.nbi"))
    assert (where / "drrs-kernels.sha256").read_text().strip() == fast.kernel_source_hash(here)
    assert not fast._refresh_cache(here)


def test_kernel_caches_beside_the_concepts_are_refreshed_too(tmp_path, monkeypatch):
    """A kernel beside its concept (drrs.model, drrs.effects.dynamics) is cached beside
    that module: a change to any kernel module clears those caches as well (the
    extended plant's RK4 compiles in drrs.model's accelerations)."""
    import numba

    from drrs import fast

    here = tmp_path / "pkg" / "fast"
    for name in fast.KERNEL_MODULES:
        (here / name).parent.mkdir(parents=True, exist_ok=True)
        (here / name).write_text(f"# {name}\n")
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path / "numba"))
    folders = fast.kernel_cache_dirs(here)
    assert folders[0] == fast.numba_cache_dir(here)
    assert fast.numba_cache_dir(here, "../model.py") in folders
    assert fast.numba_cache_dir(here, "../effects/dynamics.py") in folders
    assert len(set(folders)) == len(folders) > 3
    assert fast._refresh_cache(here)
    for folder in folders:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "m.f-1.py311.nbi").write_text("index")
    assert not fast._refresh_cache(here)  # unchanged sources: every cache kept
    assert all(list(f.glob("*.nbi")) for f in folders)
    (here / "../model.py").write_text("# the accelerations changed\n")
    assert fast._refresh_cache(here)
    assert not any(list(f.glob("*.nbi")) for f in folders)


@pytest.mark.slow
def test_tabulated_commands_run_compiled_and_agree_with_the_reference():
    """Commands other than steps and harmonics run on the compiled path through a table
    (r, dr, ddr at the base step, held for servo commands, linear otherwise): they
    agree with the readable path, which evaluates the command itself."""
    from drrs.commands import Steps

    p = drrs.preset("paper")
    t = np.linspace(0.0, 8.0, 801)
    r = np.column_stack([0.5 * np.sin(t / 2), 0.5 * np.cos(t / 2)])
    cases = [
        # linear samples: dr jumps at every sample, which the table smears over one base
        # step (measured 6.7e-5 rad; the reference path itself moves 1.3e-5 to 2.9e-4 rad
        # from 1 ms to 0.25 ms steps)
        (drrs.SampledCommand(t, r, interp="linear"), 2e-4),
        (drrs.SampledCommand(t, r, interp="cubic"), 1e-6),  # measured 5e-8: h^2/8 |r''|
        (drrs.FunctionCommand(lambda s: np.array([0.5 * math.sin(s / 2), 0.5 * math.cos(s / 2)])),
         1e-6),  # measured 1e-8
        # switches on the base-step grid are kept exactly (measured 0)
        (Steps(times=[0.0, 3.0, 5.5], values=[[0.2, 0.5], [0.5, -0.3], [0.0, 1.0]]), 1e-9),
    ]  # fmt: skip
    for cmd, tol in cases:
        for ctrl in ("oracle", "robust"):
            fast = drrs.simulate(p, controller=ctrl, command=cmd, duration=8.0)
            ref = drrs.simulate(p, controller=ctrl, command=cmd, duration=8.0, engine="reference")
            assert fast.meta["engine"] == "fast"
            assert fast.status == ref.status == "ok"
            assert np.max(np.abs(fast.x - ref.x)) < tol, (type(cmd).__name__, ctrl)


def test_unresolved_runs_stop_on_both_engines_at_the_same_step():
    """A violent run (the paper's design on a Monte-Carlo plant whose loop blows up)
    whose step control cannot hold its tolerance even at dt/2^14 ends 'unresolved' at
    the same base step on both engines; without the option it goes on."""
    from drrs.montecarlo import sample_draws

    d = sample_draws(100, 0)[17]
    kw = dict(
        controller="paper",
        command=drrs.Step(d.step),
        duration=20.0,
        dt=5e-3,
        output_dt=0.05,
        atol=1e-6,
        rtol=1e-4,
    )
    a = drrs.simulate(d.params, engine="fast", stop_unresolved=True, **kw)
    b = drrs.simulate(d.params, engine="reference", stop_unresolved=True, **kw)
    assert a.status == b.status == "unresolved"
    assert not a.ok
    assert a.t[-1] == b.t[-1] < 20.0
    assert "could not hold its tolerance" in a.message
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-6)
    c = drrs.simulate(d.params, engine="fast", **kw)  # default: accepted, the run goes on
    assert c.t[-1] > a.t[-1]
    assert c.status != "unresolved"


def test_dyadic_etdrk4_says_when_the_deepest_step_misses_the_tolerance():
    """dy/dt = -k y with RK4 (L = 0): stable and accurate for k h small, hopeless
    for k h = 250 at the deepest allowed step h = dt/4."""
    from drrs.integrators import DyadicETDRK4

    def make(k):
        return DyadicETDRK4(
            lambda t, y: -k * y, np.zeros(1), 1.0, atol=1e-9, rtol=1e-9, max_depth=2
        )

    stiff = make(1e3)
    y = stiff.advance(0.0, np.array([1.0]))
    assert np.all(np.isfinite(y))
    assert stiff.unresolved
    calm = make(1e-3)
    calm.advance(0.0, np.array([1.0]))
    assert not calm.unresolved


@pytest.mark.parametrize("controller", ["pid", "lqr"])
@pytest.mark.parametrize(
    "command",
    [
        drrs.Step([0.5, -0.7]),
        drrs.Harmonic(),
        drrs.FunctionCommand(
            lambda t: [0.2 * np.sin(t), 0.1 * t],
            dr=lambda t: [0.2 * np.cos(t), 0.1],
            ddr=lambda t: [-0.2 * np.sin(t), 0.0],
        ),
    ],
    ids=["step", "harmonic", "function"],
)
def test_baselines_run_compiled_and_equal_the_reference(controller, command):
    """pid and lqr are linear laws Omega = -Kx (x - [r, dr]) + Kq q + M ddr whose
    servo integrates r - phi under every command; the compiled kind reproduces them."""
    from drrs.montecarlo import sample_draws

    for p in (drrs.preset("paper"), sample_draws(3, 4)[2].params):
        assert fast_supported(drrs.make_controller(controller, p), command)
        a = drrs.simulate(p, controller=controller, command=command, duration=8.0, engine="fast")
        b = drrs.simulate(
            p, controller=controller, command=command, duration=8.0, engine="reference"
        )
        # a function command runs from a table, linear between base steps (dt^2/8 r'')
        tol = 1e-9 if isinstance(command, (drrs.Step, drrs.Harmonic)) else 1e-6
        assert a.status == b.status
        assert a.t.shape == b.t.shape
        np.testing.assert_allclose(a.x, b.x, rtol=0, atol=tol)
        # compare Omega = w |w| (the rotor speed's square root amplifies near 0)
        om_a, om_b = a.omega * np.abs(a.omega), b.omega * np.abs(b.omega)
        scale = max(1.0, float(np.max(np.abs(om_b))))
        np.testing.assert_allclose(om_a, om_b, rtol=0, atol=tol * scale)


@pytest.mark.parametrize("plant", ["gimbal", "paper"])
def test_fast_equals_reference_where_the_step_control_halves(plant):
    """A 50 ms base step on the paper's step: the error estimate halves the
    steps of the transient (to 6.25 ms), alike on both engines."""
    kw = {"controller": "paper", "duration": 2.0, "dt": 0.05, "output_dt": 0.05, "plant": plant}
    a = drrs.simulate(drrs.preset("paper"), engine="fast", **kw)
    b = drrs.simulate(drrs.preset("paper"), engine="reference", **kw)
    assert a.meta["smallest_step"] == b.meta["smallest_step"] < kw["dt"] / 4
    _assert_same(a, b)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-12)


def test_a_kinds_module_outside_the_list_clears_the_loops_when_it_changes(tmp_path, monkeypatch):
    """A controller kind registered from a module not in KERNEL_MODULES is stamped on its own:
    the loops compiled with its implementations are dropped when its source changes."""
    from numba.core import config

    from drrs import fast

    monkeypatch.setattr(config, "CACHE_DIR", "")
    here = tmp_path / "fast"
    here.mkdir()
    for name in fast.KERNEL_MODULES:
        (here / name).parent.mkdir(parents=True, exist_ok=True)
        (here / name).write_text(f"# {name}\n")
    cache = here / "__pycache__"
    cache.mkdir()
    mine = tmp_path / "my_controller.py"
    mine.write_text("# my kind\n")
    loops = (cache / "kernels.run-1.py311.nbi", cache / "sampled_kernels.sampled_run-1.py311.nbi")
    other = cache / "jit.other-1.py311.nbi"  # not a loop: kept
    for f in (*loops, other):
        f.write_text("index")
    assert fast.refresh_for(mine, here)  # first seen: the loops are cleared, the module stamped
    assert not any(f.exists() for f in loops)
    assert other.exists()
    for f in loops:
        f.write_text("index")
    assert not fast.refresh_for(mine, here)  # unchanged: kept
    assert all(f.exists() for f in loops)
    mine.write_text("# my kind, edited\n")
    assert fast.refresh_for(mine, here)
    assert not any(f.exists() for f in loops)
    # a module of the list is covered by the package's own stamp: nothing to do here
    assert not fast.refresh_for(here / "kernels.py", here)
