"""The ``abdomen`` stage: what abdomen flexion adds as a second actuator.

- **Authority**: the abdomen set's columns of the cycle-averaged control matrix B
  (:func:`hawkmoth_gym.analyses.linear.cycle_averaged_model`, ``action_set="abdomen"``: a
  held abdomen pitch or yaw of one unit action, ±15° by default) beside the wing
  parameters' columns, rows u v w p q r per wingbeat in table N units.
- **Hover**: the LQR of the default set against the LQR of the abdomen set (the same
  weights, the two extra actions weighted like the others) on the evaluate machinery's
  scenarios (:func:`hawkmoth_gym.evaluate.evaluate_controller`: the study's six
  disturbance sets and seeded gust episodes): survival and rms position error.
- **Flower tracking**: the LQR tracker (:class:`hawkmoth_gym.controllers.LQRTracker`) of
  each set on ``HawkmothFlowerTrack-v0``: gain and phase at each stimulus frequency
  (:func:`hawkmoth_gym.analyses.tracking.run_frequency_response`).
- **PPO**: the abdomen policies ``ppo_hover_abdomen`` / ``ppo_flower_abdomen`` when they
  are shipped (``hawkmoth_gym/data/policies/``), "not trained" otherwise.
- **Throughput** (:func:`throughput`): env steps per second of the abdomen set with a
  moving abdomen against the default set, paired in interleaved rounds.
"""

from __future__ import annotations

import json
import statistics
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..markdown import md_table, sig
from .base import AnalysisResult, Renderers, Stage

#: The policies of the abdomen set (trained by the flower/PPO work once the core landed).
ABDOMEN_POLICIES = {"hover": "ppo_hover_abdomen", "flower": "ppo_flower_abdomen"}
#: The rows of B shown (the dynamic states; the kinematic rows carry no action).
B_ROWS = ("u", "v", "w", "p", "q", "r")


@dataclass(frozen=True)
class Config:
    """What the abdomen stage runs."""

    #: Gust episodes per level of the hover comparison (plus the six study disturbances).
    episodes_per_level: int = 2
    #: Length of each hover episode, wingbeats.
    max_wingbeats: float = 60.0
    #: Common 10 s periods of the tracking run (the first skipped as the transient).
    tracking_periods: int = 2
    seed: int = 0
    #: Measure the throughput too (seconds of timing per round; 0: skip).
    throughput_time: float = 0.0


def authority(threads: int | None = None) -> dict[str, Any]:
    """The abdomen set's cycle-averaged B: ``{"actions", "rows", "B"}`` (rows
    :data:`B_ROWS`, per wingbeat, table N units per unit normalised action)."""
    from ..analyses.linear import cycle_averaged_model

    model = cycle_averaged_model(action_set="abdomen", threads=threads)
    idx = [model.state_names.index(s) for s in B_ROWS]
    return {
        "actions": list(model.action_names),
        "rows": list(B_ROWS),
        "B": np.asarray(model.B)[idx].tolist(),
        "action_ranges": model.info.get("action_ranges", {}),
    }


def _policy(kind: str) -> Path | None:
    root = Path(__file__).resolve().parents[1] / "data" / "policies" / ABDOMEN_POLICIES[kind]
    path = root / "model.zip"
    return path if path.is_file() else None


def hover_comparison(config: Config) -> dict[str, Any]:
    """Survival and rms position error of the LQR of each set (and of the abdomen PPO
    policy when shipped) on the evaluate scenarios."""
    from ..controllers import LQRController, PPOController
    from ..evaluate import evaluate_controller

    out: dict[str, Any] = {}
    for set_name in ("default", "abdomen"):
        ov = {"action_set": set_name}
        ctrl = LQRController.from_env_config(ov)
        ev = evaluate_controller(
            ctrl,
            f"lqr_{set_name}",
            episodes_per_level=config.episodes_per_level,
            seed=config.seed,
            env_overrides=ov,
            max_wingbeats=config.max_wingbeats,
        )
        out[f"lqr_{set_name}"] = ev.summary()
    from ..resources import policy_path

    ev = evaluate_controller(
        PPOController.load(policy_path("ppo_hover")),
        "ppo_default",
        episodes_per_level=config.episodes_per_level,
        seed=config.seed,
        max_wingbeats=config.max_wingbeats,
    )
    out["ppo_default"] = ev.summary()
    path = _policy("hover")
    if path is None:
        out["ppo_abdomen"] = "not trained"
    else:
        ev = evaluate_controller(
            PPOController.load(path),
            "ppo_abdomen",
            episodes_per_level=config.episodes_per_level,
            seed=config.seed,
            max_wingbeats=config.max_wingbeats,
        )
        out["ppo_abdomen"] = ev.summary()
    return out


def tracking_comparison(config: Config) -> dict[str, Any]:
    """Gain and phase of the LQR tracker of each set on the flower (calm air)."""
    from ..analyses import tracking
    from ..controllers import LQRTracker

    out: dict[str, Any] = {}
    for set_name in ("default", "abdomen"):
        ov = {"action_set": set_name, "gust": "none"}
        tracker = LQRTracker.from_env_config(ov)
        r = tracking.run_frequency_response(
            lambda env, t=tracker: t, ov, periods=config.tracking_periods, seed=config.seed
        )
        out[f"lqr_{set_name}"] = {
            k: r[k]
            for k in ("frequency_response", "tracking_error_rms_R", "survived", "stimulus")
            if k in r
        }
    # the tracking stage's measurement of a saved policy in the env it was trained in
    from ..resources import policy_path
    from .tracking import Config as TrackingConfig
    from .tracking import measure

    policies = {"ppo_default": policy_path("ppo_flower"), "ppo_abdomen": _policy("flower")}
    for name, path in policies.items():
        if path is None:
            out[name] = "not trained"
            continue
        r = measure(
            TrackingConfig(periods=config.tracking_periods, seed=config.seed, survival_seeds=0),
            str(path),
        )
        out[name] = {
            k: r[k]
            for k in ("frequency_response", "tracking_error_rms_R", "survived", "stimulus")
            if k in r
        }
    return out


def throughput(
    min_time: float = 1.0, rounds: int = 10, n: int = 64, threads: int = 1
) -> dict[str, Any]:
    """Env steps per second of the abdomen set with a moving abdomen (abdomen actions
    0.5 / −0.4, alternating sign every step, so every control step blends) against the
    hover env's default set (zero actions), single env and the native vector env at N =
    ``n``, in interleaved rounds: the best rate of each and the median ratio within a
    round (paired)."""
    import gymnasium as gym

    from ..vector import HawkmothVectorEnv

    def single(action_set: str, moving: bool) -> Callable[[], int]:
        env = gym.make("HawkmothHover-v0", action_set=action_set, gust="none").unwrapped
        env.reset(seed=0)
        dim = int(np.prod(env.action_space.shape or (0,)))
        acts = [np.zeros(dim, dtype=np.float32) for _ in range(2)]
        if moving:
            acts[0][7:] = (0.5, -0.4)
            acts[1][7:] = (-0.5, 0.4)

        def run() -> int:
            for k in range(50):
                _, _, term, trunc, _ = env.step(acts[k % 2])
                if term or trunc:
                    env.reset()
            return 50

        return run

    def vector(action_set: str, moving: bool) -> Callable[[], int]:
        venv = HawkmothVectorEnv(
            num_envs=n, num_threads=threads, gust="none", action_set=action_set
        )
        venv.reset(seed=0)
        dim = len(venv.action_names)
        acts = [np.zeros((n, dim), dtype=np.float32) for _ in range(2)]
        if moving:
            acts[0][:, 7:] = (0.5, -0.4)
            acts[1][:, 7:] = (-0.5, 0.4)
        steps = max(1, 400 // n)

        def run() -> int:
            for k in range(steps):
                venv.step(acts[k % 2])
            return steps * n

        return run

    runs = {
        ("single", "default"): single("default", False),
        ("single", "abdomen"): single("abdomen", True),
        (f"vector_{n}", "default"): vector("default", False),
        (f"vector_{n}", "abdomen"): vector("abdomen", True),
    }
    best = dict.fromkeys(runs, 0.0)
    ratios: dict[str, list[float]] = {"single": [], f"vector_{n}": []}
    for _ in range(rounds):
        rates = {}
        for key, fn in runs.items():
            done, start = 0, time.perf_counter()
            while time.perf_counter() - start < min_time / rounds:
                done += fn()
            rates[key] = done / (time.perf_counter() - start)
            best[key] = max(best[key], rates[key])
        for kind in ratios:
            ratios[kind].append(rates[(kind, "abdomen")] / rates[(kind, "default")])
    return {
        "steps_per_s": {f"{k[0]}/{k[1]}": v for k, v in best.items()},
        "abdomen_over_default": {k: statistics.median(v) for k, v in ratios.items()},
        "threads": threads,
        "rounds": rounds,
    }


def run(config: Config = Config(), inputs: Mapping[str, Any] | None = None) -> AnalysisResult:
    data: dict[str, Any] = {
        "authority": authority(),
        "hover": hover_comparison(config),
        "tracking": tracking_comparison(config),
    }
    if config.throughput_time > 0:
        data["throughput"] = throughput(config.throughput_time)
    return AnalysisResult(data, RENDERERS)


def _authority_rows(a: Mapping[str, Any]) -> list[list[str]]:
    B = np.asarray(a["B"])
    return [
        [name, *(sig(B[i, j], 2) for i in range(len(a["rows"])))]
        for j, name in enumerate(a["actions"])
    ]


def _summary_cell(s: Any) -> tuple[str, str]:
    if not isinstance(s, Mapping):
        return (str(s), "")
    overall = s.get("overall", s)
    return (sig(overall.get("survival_rate")), sig(overall.get("mean_rms_position_R")))


def table(data: Mapping[str, Any]) -> str:
    a = data["authority"]
    lines = ["B (per wingbeat, table N units per unit action):"]
    lines += md_table(["action", *a["rows"]], _authority_rows(a))
    lines += ["Hover (survival, rms position R):"]
    lines += md_table(
        ["controller", "survival", "rms R"],
        [[k, *_summary_cell(v)] for k, v in data["hover"].items()],
    )
    return "\n".join(lines)


def markdown(data: Mapping[str, Any], figures: Sequence[Path], out_dir: Path) -> list[str]:
    a = data["authority"]
    md = [
        "The abdomen set's columns of the cycle-averaged control matrix B (a held "
        "abdomen deflection of one unit action) beside the wing parameters' (rows per "
        "wingbeat, table N units):",
    ]
    md += md_table(["action", *a["rows"]], _authority_rows(a))
    md += [
        "LQR and PPO of the default set against those of the abdomen set on the hover scenarios:"
    ]
    md += md_table(
        ["controller", "survival", "rms position (R)"],
        [[k, *_summary_cell(v)] for k, v in data["hover"].items()],
    )
    measured = {k: v for k, v in data["tracking"].items() if isinstance(v, Mapping)}
    freqs = [p.get("frequency_hz") for p in next(iter(measured.values()))["frequency_response"]]
    rows = []
    for i, f in enumerate(freqs):
        row = [sig(f)]
        for v in measured.values():
            pts = v.get("frequency_response", [])
            p = pts[i] if i < len(pts) else {}
            row.append(f"{sig(p.get('gain'))} / {sig(p.get('phase_deg'))}")
        rows.append(row)
    untrained = [k for k, v in data["tracking"].items() if not isinstance(v, Mapping)]
    for f in figures:
        md += [f"![Flower tracking with and without the abdomen](figures/{f.name})", ""]
    md += [
        "Flower tracking (the LQR tracker and the shipped PPO tracker of each set, calm air; "
        "rms tracking error: "
        + ", ".join(
            f"{k} {sig(v.get('tracking_error_rms_R'))} R"
            for k, v in data["tracking"].items()
            if isinstance(v, Mapping)
        )
        + "):"
    ]
    md += md_table(["f (Hz)", *(f"{k} gain / phase (deg)" for k in measured)], rows)
    if untrained:
        md += [f"Not trained: {', '.join(untrained)}.", ""]
    if "throughput" in data:
        t = data["throughput"]["abdomen_over_default"]
        md += [f"Throughput, abdomen set over default (median paired ratio): {json.dumps(t)}"]
    return md


#: The Bode plot of flower tracking with and without the abdomen.
BODE_FIGURE = "abdomen_tracking_bode.png"


def _plot(data: dict[str, Any], out_dir: Path) -> list[Path]:
    from .tracking import bode_plot

    runs = {k: v for k, v in data["tracking"].items() if isinstance(v, Mapping)}
    return [bode_plot(runs, Path(out_dir) / BODE_FIGURE)] if runs else []


RENDERERS = Renderers(
    document="abdomen",
    to_json=lambda d: json.dumps(d, indent=2),
    table=table,
    plot=_plot,
    markdown=markdown,
)

STAGE = Stage(
    name="abdomen",
    help="abdomen flexion as a second actuator: authority, LQR with and without it",
    description=(
        "The abdomen set's control-matrix columns, and the LQR of the default set against "
        "the LQR of the abdomen set on the hover scenarios and on flower tracking."
    ),
    run=run,
    config=Config,
    heading="Abdomen flexion",
    command=False,
)
