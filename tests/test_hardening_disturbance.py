"""Gust settings that passed validation panicked, aborted or exhausted
memory (pulse/gust counts grew with rate × horizon, drawn at every reset). Each repro of the
issue is kept here; the fix draws the events lazily in 32 s blocks (rust/disturbance/
schedule.rs), bounds the rates and keeps the turbulence grid to the horizon. The seeded
realisations of every horizon the project uses are unchanged (version 2 of the scenario
stream equals version 1 for windows up to one block)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from hawkmoth_gym import ConfigError
from hawkmoth_gym._core import BatchEnv
from hawkmoth_gym.config import build_config
from hawkmoth_gym.env import HawkmothHoverEnv

# rust/disturbance/schedule.rs MAX_EVENT_RATE_HZ, MAX_GUST_DURATION_S
MAX_RATE_HZ = 100.0
MAX_GUST_S = 10.0


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("pulse_rate_hz", 1e18),  # was: PanicException "capacity overflow"
        ("pulse_rate_hz", 1e17),  # was: abort (memory)
        ("gust_rate_hz", 1e19),  # was: abort (memory)
        ("gust_rate_hz", 1e20),  # was: a silently calm episode
        ("pulse_rate_hz", 1e300),
        ("pulse_rate_hz", MAX_RATE_HZ * (1 + 1e-12)),
        ("gust_rate_hz", float("inf")),
        ("gust_rate_hz", float("nan")),
        ("pulse_rate_hz", -1.0),
    ],
)
def test_absurd_rates_are_config_errors_naming_the_field(field: str, value: float) -> None:
    with pytest.raises(ConfigError, match=re.escape(f"gust_parameters.{field}")):
        BatchEnv([build_config(gust="custom", **{f"gust_parameters__{field}": value})], [0])


def test_gust_durations_are_bounded() -> None:
    with pytest.raises(ConfigError, match=re.escape("gust_parameters.gust_duration_s")):
        build_config(gust="custom", gust_parameters__gust_duration_s=[0.1, MAX_GUST_S * 2])
    build_config(gust="custom", gust_parameters__gust_duration_s=[0.1, MAX_GUST_S])


def test_the_largest_rates_run_and_disturb() -> None:
    """At the bound the episode is heavily disturbed (not silently calm, as ≥ 1e20 was)."""
    common = {"gust": "custom", "max_tilt_deg": 180.0, "max_position_error_r": 1e6}
    calm = BatchEnv(
        [
            build_config(
                **{
                    **common,
                    "gust_parameters__turbulence_intensity_mps": 0.0,
                    "gust_parameters__steady_wind_max_mps": 0.0,
                    "gust_parameters__pulse_rate_hz": 0.0,
                    "gust_parameters__gust_rate_hz": 0.0,
                }
            )
        ],
        [0],
    )
    busy = BatchEnv(
        [
            build_config(
                **{
                    **common,
                    "gust_parameters__turbulence_intensity_mps": 0.0,
                    "gust_parameters__steady_wind_max_mps": 0.0,
                    "gust_parameters__pulse_rate_hz": MAX_RATE_HZ,
                    "gust_parameters__gust_rate_hz": MAX_RATE_HZ,
                }
            )
        ],
        [0],
    )
    a = np.zeros((1, calm.action_dim))
    for _ in range(30):  # 15 wingbeats: past the 5-wingbeat quiet start
        obs_calm = calm.step(a)[0]
        obs_busy = busy.step(a)[0]
    speed = lambda o: float(np.linalg.norm(o[0, :3]))  # noqa: E731 - body velocity / U
    assert np.all(np.isfinite(obs_busy))
    assert speed(obs_busy) > 10 * speed(obs_calm) + 1e-3


def test_a_huge_horizon_resets_and_steps() -> None:
    """``max_wingbeats=1e9`` (a user's "no limit") aborted in WindField::new at reset."""
    env = HawkmothHoverEnv(gust="moderate", max_wingbeats=1e9)
    obs, _ = env.reset(seed=3)
    for _ in range(20):
        obs, _, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape))
        assert not truncated
        if terminated:
            break
    assert np.all(np.isfinite(obs))


RSS_PROBE = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    from hawkmoth_gym._core import BatchEnv
    from hawkmoth_gym.config import build_config

    def rss_kib():
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])

    horizon = float(sys.argv[1])
    n = 32
    cfg = build_config(gust="custom", max_wingbeats=horizon, gust_parameters__pulse_rate_hz=100.0,
                       gust_parameters__gust_rate_hz=100.0)
    before = rss_kib()
    env = BatchEnv([cfg] * n, list(range(n)))
    a = np.zeros((n, env.action_dim))
    for _ in range(4):
        env.reset()
        for _ in range(4):
            env.step(a)
    print(json.dumps({"grown_kib": rss_kib() - before}))
    """
)


def _grown_kib(horizon: float, cwd: Path) -> int:
    out = subprocess.run(
        [sys.executable, "-c", RSS_PROBE, repr(horizon)],
        check=True,
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,  # (not the source tree, whose hawkmoth_gym has no extension)
    )
    return json.loads(out.stdout.strip().splitlines()[-1])["grown_kib"]


def test_memory_per_env_does_not_grow_with_the_horizon(tmp_path: Path) -> None:
    """32 envs at the largest rates, horizons of 10⁴ and 10⁹ wingbeats (both past the
    turbulence period, so both keep its full grid): drawn at once, the second would need
    ≈ 2·10¹⁰ events per env. In blocks the two cost the same, within a few MiB."""
    short = _grown_kib(1e4, tmp_path)
    long = _grown_kib(1e9, tmp_path)
    print(f"RSS grown: {short} KiB at 1e4 wingbeats, {long} KiB at 1e9")
    assert long < short + 8 * 1024, (short, long)
    # and what is held is bounded: ≤ 768 KiB of turbulence + a few blocks per env, plus the
    # shared model, trim and thread pool
    assert long < 32 * 2 * 1024 + 64 * 1024, long
