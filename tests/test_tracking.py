"""The frequency-response method of ``hawkmoth tracking`` on systems with known transfer
functions (hawkmoth_gym.analyses.tracking)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hawkmoth_gym.analyses.tracking import frequency_response

FREQS = [0.2, 0.3, 0.5, 0.7, 1.1, 1.7, 2.9, 4.3]  # prime multiples of 0.1 Hz: period 10 s
PERIOD, DT = 10.0, 0.01


def sum_of_sines(t: np.ndarray, freqs=FREQS) -> np.ndarray:
    rng = np.random.default_rng(0)
    phases = rng.uniform(-np.pi, np.pi, len(freqs))
    return sum(np.sin(2 * np.pi * f * t + p) / f for f, p in zip(freqs, phases, strict=True))


def first_order_lag(u: np.ndarray, tau: float, dt: float) -> np.ndarray:
    """Exact zero-order-hold discretisation of ``τ ẏ = u − y``, from rest."""
    a = np.exp(-dt / tau)
    y = np.zeros_like(u)
    for n in range(1, len(u)):
        y[n] = a * y[n - 1] + (1 - a) * u[n - 1]
    return y


def test_a_pure_delay_and_gain_are_recovered_exactly() -> None:
    """y(t) = 0.7 u(t − 0.05 s): gain 0.7, phase −360° f · 0.05 s at every frequency."""
    t = np.arange(3000) * DT
    u = sum_of_sines(t)
    y = 0.7 * sum_of_sines(t - 0.05)
    points = frequency_response(u, y, DT, FREQS, PERIOD)
    for p in points:
        expected = -360.0 * p.frequency_hz * 0.05
        assert p.gain == pytest.approx(0.7, abs=1e-9)
        assert p.phase_deg == pytest.approx(expected, abs=1e-7)
        assert p.coherence == pytest.approx(1.0, abs=1e-12)


def test_a_first_order_lag_follows_its_transfer_function() -> None:
    """The sampled lag τ ẏ = u − y (ZOH): H(z) = (1 − a) z⁻¹ / (1 − a z⁻¹), a = e^{−dt/τ};
    the first 10 s period (the transient) is skipped."""
    tau = 0.2
    t = np.arange(4000) * DT
    u = sum_of_sines(t)
    y = first_order_lag(u, tau, DT)
    a = np.exp(-DT / tau)
    points = frequency_response(u, y, DT, FREQS, PERIOD, skip_periods=1)
    for p in points:
        z = np.exp(2j * np.pi * p.frequency_hz * DT)
        h = (1 - a) / z / (1 - a / z)
        assert p.gain == pytest.approx(abs(h), rel=1e-4)
        assert p.phase_deg == pytest.approx(np.degrees(np.angle(h)), abs=1e-2)
    # near unity at low frequency, falling with a growing lag above 1/(2πτ) ≈ 0.8 Hz
    assert points[0].gain > 0.95 and points[-1].gain < 0.2
    assert points[-1].phase_deg < -75.0


def test_noise_lowers_the_coherence_and_bad_input_is_refused() -> None:
    t = np.arange(4000) * DT
    u = sum_of_sines(t)
    y = u + np.random.default_rng(1).normal(0, 3.0, len(u))
    points = frequency_response(u, y, DT, FREQS, PERIOD)
    # the 1/f stimulus is weakest at the top: there the noise dominates
    assert points[0].coherence > 0.9 > points[-1].coherence
    single = frequency_response(u[:1999], u[:1999], DT, FREQS, PERIOD)
    assert single[0].coherence is None and single[0].gain == pytest.approx(1.0)
    with pytest.raises(ValueError, match="whole multiple"):
        frequency_response(u, u, DT, [0.25], PERIOD)
    with pytest.raises(ValueError, match="no whole period"):
        frequency_response(u[:1500], u[:1500], DT, FREQS, PERIOD, skip_periods=1)


def test_snapped_frequencies_fall_on_whole_periods_of_the_control_step() -> None:
    from hawkmoth_gym.analyses.tracking import DEFAULT_MULTIPLES, snap_frequencies

    dt = 0.015878934431435062  # a half stroke of the trimmed default wingbeat, s
    freqs, n = snap_frequencies(DEFAULT_MULTIPLES, dt)
    assert n == 630
    for k, f in zip(DEFAULT_MULTIPLES, freqs, strict=True):
        assert f * n * dt == pytest.approx(k, abs=1e-12)
        assert abs(f - 0.1 * k) / (0.1 * k) < dt / 20.0


# --- the H1 estimate of the chirp -----------------------------------------------------


def test_the_chirp_h1_estimate_recovers_a_first_order_lag() -> None:
    """A linear chirp 0.2-20 Hz over 40 s through τ ẏ = u − y (ZOH, τ = 0.05 s): H1 over
    8 s Hann segments matches H(z) in the middle of the band, coherence ≈ 1."""
    from hawkmoth_gym.analyses.tracking import chirp_response

    dt, tau, dur = 0.005, 0.05, 40.0
    t = np.arange(round(dur / dt)) * dt
    f0, f1 = 0.2, 20.0
    u = np.sin(2 * np.pi * (f0 * t + 0.5 * (f1 - f0) / dur * t**2))
    y = first_order_lag(u, tau, dt)
    a = np.exp(-dt / tau)
    freqs = [2.9, 4.3, 7.9, 13.7]
    for p in chirp_response(u, y, dt, freqs, segment_s=8.0):
        z = np.exp(2j * np.pi * p.frequency_hz * dt)
        h = (1 - a) / z / (1 - a / z)
        assert p.gain == pytest.approx(abs(h), rel=0.03)
        assert p.phase_deg == pytest.approx(np.degrees(np.angle(h)), abs=2.0)
        assert 0.97 < p.coherence <= 1.0 + 1e-12
    with pytest.raises(ValueError, match="do not fit"):
        chirp_response(u[:100], y[:100], dt, freqs, segment_s=8.0)


# --- the tracking stage ---------------------------------------------------------------

#: The keys of CLI.md's ``hawkmoth tracking`` document, and of each frequency entry.
CLI_KEYS = {"controller", "stimulus", "axis", "frequency_response", "tracking_error_rms_R"}
CLI_KEYS |= {"survived"}
POINT_KEYS = {"frequency_hz", "gain", "phase_deg", "coherence"}


@pytest.fixture(scope="module")
def calm_runs() -> dict:
    """Open loop, the LQR tracker and the hover LQR on the default sum of sines, calm air,
    seed 0, 3 common periods (the first skipped), no survival repeats."""
    from hawkmoth_gym.stages import tracking

    cfg = tracking.Config(
        controllers=("open-loop", "lqr", "lqr-hover"), survival_seeds=0, lenient=False
    )
    return tracking.run(cfg).runs


def test_the_stage_writes_the_cli_document(calm_runs: dict, tmp_path) -> None:
    from hawkmoth_gym.stages import REPORT_STAGES, tracking

    assert tracking.STAGE in REPORT_STAGES and tracking.STAGE.heading
    doc = calm_runs["lqr"]
    assert CLI_KEYS <= set(doc)
    assert doc["controller"] == "lqr" and doc["stimulus"] == "sum-of-sines"
    assert doc["axis"] == "lateral" and doc["periods_analysed"] == 2
    assert len(doc["frequency_response"]) == 11
    for p in doc["frequency_response"]:
        assert POINT_KEYS <= set(p)
    result = tracking.Result(calm_runs)
    docs = result.documents()
    assert set(docs) == {"tracking_open-loop", "tracking_lqr", "tracking_lqr-hover"}
    assert json.loads(docs["tracking_lqr"]) == json.loads(json.dumps(doc))
    (png,) = result.plot(tmp_path)
    assert png.name == tracking.BODE_FIGURE and png.stat().st_size > 10_000
    md = "\n".join(result.markdown(tmp_path))
    assert "tracking_bode.png" in md and "open-loop gain / phase" in md


def test_open_loop_loses_the_flower_and_the_lqr_tracks_it(calm_runs: dict) -> None:
    """Open loop never moves sideways (gain 0) and drifts out of the termination radius;
    the LQR tracker follows at low frequency with a small lag and beats the hover LQR."""
    ol, lqr, hover = calm_runs["open-loop"], calm_runs["lqr"], calm_runs["lqr-hover"]
    assert not ol["survived"]
    assert all(p["gain"] < 1e-6 for p in ol["frequency_response"])
    assert lqr["survived"] and hover["survived"]
    low = lqr["frequency_response"][0]
    assert low["frequency_hz"] == pytest.approx(0.2, rel=1e-3)
    assert abs(low["gain"] - 1.0) < 0.1 and abs(low["phase_deg"]) < 10.0
    assert low["error_ratio"] < 0.1
    # the hover LQR lags more at low frequency and follows less of the flower overall
    assert hover["frequency_response"][0]["phase_deg"] < -15.0
    assert lqr["tracking_error_rms_R"] < 0.7 * hover["tracking_error_rms_R"]
    # both roll off: at 19.9 Hz the moth follows a small fraction of the flower
    assert lqr["frequency_response"][-1]["gain"] < 0.3


def test_coherence_is_a_fraction(calm_runs: dict) -> None:
    for name in ("lqr", "lqr-hover"):
        for p in calm_runs[name]["frequency_response"]:
            assert 0.0 <= p["coherence"] <= 1.0 + 1e-12
            # a linear-looking, noise-free loop in calm air: close to 1 where it tracks
            if p["frequency_hz"] < 5.0:
                assert p["coherence"] > 0.95


def test_runs_repeat_bit_for_bit_under_the_seed_and_gusts() -> None:
    from hawkmoth_gym.analyses.tracking import run_frequency_response
    from hawkmoth_gym.stages.tracking import controller_factory

    ov = {"gust": "moderate"}
    a, b, c = (
        run_frequency_response(controller_factory("lqr", ov), ov, periods=1, seed=s)
        for s in (3, 3, 4)
    )
    assert a == b
    assert a["tracking_error_rms_R"] != c["tracking_error_rms_R"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--controller", "bogus"], "--controller: expected open-loop"),
        (["--controller", "lqr", "--stimulus", "square"], "--stimulus: expected sum-of-sines"),
        (["--controller", "/no/such/policy.zip"], "no saved policy at /no/such/policy.zip"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(argv, message, capsys) -> None:
    from hawkmoth_gym import cli

    assert cli.main(["tracking", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and err[0].startswith("hawkmoth tracking:")


def test_ppo_names_the_missing_tracking_policy(capsys, monkeypatch) -> None:
    """Without ``ppo_flower`` among the shipped policies (a wheel built before it)."""
    from hawkmoth_gym import cli, resources
    from hawkmoth_gym.analyses.tracking import PolicyNotFoundError
    from hawkmoth_gym.stages import tracking

    monkeypatch.setattr(resources, "policy_names", lambda: ["ppo_hover"])
    with pytest.raises(PolicyNotFoundError, match="ppo_flower") as info:
        tracking.controller_factory("ppo")
    assert info.value.field == "controller" and isinstance(info.value, FileNotFoundError)
    assert cli.main(["tracking", "--controller", "ppo"]) == 2
    assert "ppo_flower" in capsys.readouterr().err
    # the report notes it and goes on with the others
    result = tracking.run(tracking.Config(controllers=("ppo",), periods=1, survival_seeds=0))
    assert not result.runs and "ppo_flower" in result.notes[0]


@pytest.mark.usefixtures("one_torch_thread")
def test_the_shipped_tracking_policy_tracks_at_low_frequency() -> None:
    pytest.importorskip("stable_baselines3")
    from hawkmoth_gym import resources
    from hawkmoth_gym.stages import tracking

    if tracking.TRACKING_POLICY not in resources.policy_names():
        pytest.skip("no shipped tracking policy in this build")
    cfg = tracking.Config(controllers=("ppo",), periods=2, survival_seeds=0, lenient=False)
    doc = tracking.run(cfg).runs["ppo"]
    assert doc["survived"] and doc["periods_analysed"] == 1
    low = doc["frequency_response"][0]
    assert abs(low["gain"] - 1.0) < 0.1 and abs(low["phase_deg"]) < 15.0
    assert doc["frequency_response"][-1]["gain"] < 0.3


@pytest.mark.usefixtures("one_torch_thread")
def test_a_flower_policy_runs_and_a_hover_policy_is_refused(tmp_path) -> None:
    """A tiny PPO trained here on the flower env (26 observations) goes through the stage;
    the shipped hover policy (23) is refused with a typed error."""
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from hawkmoth_gym.analyses.tracking import PolicyMismatchError
    from hawkmoth_gym.flower import make_flower_sb3_vec_env
    from hawkmoth_gym.resources import POLICY
    from hawkmoth_gym.stages import tracking

    venv = VecNormalize(make_flower_sb3_vec_env(2, seed=0, num_threads=1, max_wingbeats=5))
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=64,
        batch_size=64,
        n_epochs=1,
        policy_kwargs={"net_arch": [8]},
        device="cpu",
        seed=0,
    )
    model.learn(256)
    model.save(tmp_path / "model.zip")
    venv.save(tmp_path / "vecnormalize.pkl")
    venv.close()
    path = str(tmp_path / "model.zip")
    # the policy's interface options (from its training record) are kept, the rest not
    meta = {"config": {"env": {"blend_fraction": 0.25, "reward__position": 3.0}}}
    (tmp_path / "meta.json").write_text(json.dumps(meta))
    assert tracking.policy_interface(path) == {"blend_fraction": 0.25}
    cfg = tracking.Config(controllers=(path,), periods=1, survival_seeds=0, lenient=False)
    doc = tracking.run(cfg).runs[path]
    assert CLI_KEYS <= set(doc) and doc["controller"] == path
    if POLICY.is_file():
        hover = tracking.Config(controllers=(str(POLICY),), periods=1, survival_seeds=0)
        with pytest.raises(PolicyMismatchError, match=r"\(23,\).*\(26,\)"):
            tracking.run(tracking.Config(**{**hover.__dict__, "lenient": False}))


# --- the LQR tracker ------------------------------------------------------------------


def test_euler_rotation_is_the_3_2_1_body_to_inertial_rotation() -> None:
    from hawkmoth_gym.controllers import euler_rotation

    roll, pitch, yaw = 0.3, -0.2, 1.1
    rx = np.array([[1, 0, 0], [0, np.cos(roll), -np.sin(roll)], [0, np.sin(roll), np.cos(roll)]])
    ry = np.array(
        [[np.cos(pitch), 0, np.sin(pitch)], [0, 1, 0], [-np.sin(pitch), 0, np.cos(pitch)]]
    )
    rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    (r,) = euler_rotation(np.array([[roll, pitch, yaw]]))
    np.testing.assert_allclose(r, rz @ ry @ rx, atol=1e-15)


@pytest.fixture(scope="module")
def tracker():
    from hawkmoth_gym.controllers import LQRTracker

    return LQRTracker.from_env_config({"gust": "none"})


def _level_obs(tracker, roll: float = 0.0) -> np.ndarray:
    o = np.zeros((1, len(tracker.obs_names)), dtype=np.float32)
    col = {n: i for i, n in enumerate(tracker.obs_names)}
    o[0, col["gravity_y"]], o[0, col["gravity_z"]] = np.sin(roll), np.cos(roll)
    o[0, col["cos_heading"]] = 1.0
    return o


@pytest.mark.parametrize("roll", [0.0, 0.4])
def test_the_tracker_estimates_the_flower_velocity_from_what_it_sees(tracker, roll) -> None:
    """A moth at rest watching the error fall at c (the flower moving at c) and a moth
    flying at c with a constant error (keeping up with the flower) both estimate c —
    inertial, whatever the attitude; the first step after reset estimates 0."""
    from hawkmoth_gym.controllers import euler_rotation

    c = np.array([0.0, 0.8, -0.1])  # R per wingbeat, inertial
    s, dt = tracker._speed_scale, tracker.dt
    obs = _level_obs(tracker, roll)
    rot = euler_rotation(np.array([[roll, 0.0, 0.0]]))[0]
    n = len(tracker.state_names)
    pos, vel = tracker._pos, tracker._vel

    def dx(v_inertial: np.ndarray, e: np.ndarray) -> np.ndarray:
        d = np.zeros((1, n))
        d[0, vel] = rot.T @ v_inertial / s
        d[0, pos] = e
        return d

    for moth_v, err_rate in ((np.zeros(3), -c), (c, np.zeros(3))):
        tracker.reset()
        assert np.all(tracker.flower_velocity(obs, dx(moth_v, np.zeros(3))) == 0.0)
        est = tracker.flower_velocity(obs, dx(moth_v, err_rate * dt))
        np.testing.assert_allclose(s * rot @ est[0], c, atol=1e-12)
    tracker.reset()


def test_the_tracker_survives_moderate_gusts(tracker) -> None:
    """Seeds 0 and 1 at gust moderate: 30 s each (with the attitude left out of the
    velocity estimate, seed 0 was lost after 16 s)."""
    from hawkmoth_gym.analyses.tracking import survival
    from hawkmoth_gym.controllers import LQRTracker

    gusty = LQRTracker.from_env_config({"gust": "moderate"})
    s = survival(gusty, {"gust": "moderate"}, (0, 1))
    assert s["survived"] == 2 and s["mean_survived_s"] > 29.9


def test_the_sine_and_the_chirp_agree_with_the_sum_of_sines(calm_runs: dict) -> None:
    """The hover LQR (nearly linear at these amplitudes): a 1 Hz sine lands between its
    sum-of-sines neighbours at 0.7 and 1.1 Hz; the chirp is reported from 2 Hz up, and at
    4.3 Hz its H1 is within 40 % in gain and 10° in phase of the sum of sines (the two
    estimators differ there by 26 % on the uniform 40-step grid, 28 % on the uniform
    160-step grid, 35 % on the env's reversal grid at 36 steps and 39 % at 72)."""
    from hawkmoth_gym.analyses.tracking import chirp_lowest_frequency, run_frequency_response
    from hawkmoth_gym.stages.tracking import controller_factory

    calm = {"gust": "none"}
    hover = controller_factory("lqr-hover", calm)
    sos = {round(p["frequency_hz"], 1): p for p in calm_runs["lqr-hover"]["frequency_response"]}
    (sine,) = run_frequency_response(hover, calm, "sine", periods=2)["frequency_response"]
    assert sine["frequency_hz"] == pytest.approx(1.0, rel=1e-3)
    assert sos[1.1]["gain"] < sine["gain"] < sos[0.7]["gain"]
    assert sos[1.1]["phase_deg"] < sine["phase_deg"] < sos[0.7]["phase_deg"]
    chirp = run_frequency_response(hover, calm, "chirp")
    assert chirp["survived"] and "H1" in chirp["method"]
    points = {round(p["frequency_hz"], 1): p for p in chirp["frequency_response"]}
    assert min(points) >= chirp_lowest_frequency() == pytest.approx(1.98)
    assert points[4.3]["gain"] == pytest.approx(sos[4.3]["gain"], rel=0.4)
    assert abs(points[4.3]["phase_deg"] - sos[4.3]["phase_deg"]) < 10.0
    assert points[4.3]["coherence"] > 0.95


def test_a_row_reset_forgets_only_that_row(tracker) -> None:
    """Two rows stepped together, then row 1 reset (as after a vector env's autoreset):
    row 0 goes on as a tracker that was never reset, row 1 acts as a fresh one."""
    import copy

    rng = np.random.default_rng(5)
    base = _level_obs(tracker)
    col = {n: i for i, n in enumerate(tracker.obs_names)}
    seq = []
    for _ in range(4):
        o = np.repeat(base, 2, axis=0)
        for name in ("v", "p", "error_y", "error_z"):
            o[:, col[name]] = rng.normal(0.0, 0.05, 2)
        seq.append(o)
    pair, alone, fresh, fresh0 = (copy.deepcopy(tracker) for _ in range(4))
    for ctrl in (pair, alone, fresh, fresh0):
        ctrl.reset()
    for o in seq[:3]:
        pair.act(o)
        alone.act(o[:1])
    pair.reset(rows=[1])
    a = pair.act(seq[3])
    np.testing.assert_array_equal(a[0], alone.act(seq[3][:1])[0])
    np.testing.assert_array_equal(a[1], fresh.act(seq[3][1:])[0])
    # and the history matters: a fresh tracker acts otherwise on row 0's observation
    assert not np.array_equal(a[0], fresh0.act(seq[3][:1])[0])
