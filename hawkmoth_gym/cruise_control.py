"""Baselines of ``HawkmothCruise-v0`` and their evaluation (docs/forward.md).

- :class:`CruiseOpenLoop`: the zero action, i.e. the trim schedule at the command (the
  core holds the schedule's kinematics under the zero action).
- :class:`ScheduledLQRController`: a discrete LQR about each forward trim of the env's
  schedule (the wingbeat-mean Jacobians along that trim's periodic orbit, the same
  central-difference kernel as the hover LQR, at the env's control period and action
  mapping), gains and operating points interpolated linearly in the commanded speed.
- :func:`evaluate_cruise`: seeded scenarios (gust level × seed; every seed draws its own
  command profile of steps and ramps), per controller the RMS forward-velocity tracking
  error and the survival.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _core
from .controllers import DEFAULT_STATE_SCALES, LQRController, control_period_wingbeats
from .names import STATE_NAMES

#: The LQR's states: the analyses' 12 less the along-track position X (the task leaves it
#: free, and it is neutral: no force depends on it).
CRUISE_LQR_STATES: tuple[str, ...] = tuple(n for n in STATE_NAMES if n != "X")


def _normalised(config: Mapping[str, Any] | None) -> dict[str, Any]:
    from .config import build_config
    from .cruise import with_cruise

    return dict(json.loads(build_config(with_cruise(dict(config) if config else None))))


@dataclass(frozen=True)
class ScheduleLinearModel:
    """The wingbeat-mean linear model about one forward trim (``A`` per wingbeat of that
    trim, ``B`` per unit normalised action; states :data:`CRUISE_LQR_STATES` plus X)."""

    speed_mps: float
    A: np.ndarray
    B: np.ndarray
    state_names: tuple[str, ...]
    action_names: tuple[str, ...]
    #: The orbit's wingbeat means of the 12 states (u, v, w in U; p, q, r in U/c̄;
    #: roll, pitch, yaw in rad; X, Y, Z in R, the position ones 0).
    mean_state: np.ndarray
    #: The trim's wingbeat frequency over the hover trim's.
    frequency_ratio: float
    #: The orbit's 12 states at the RK4 nodes of one wingbeat (phase 2π k / n, k < n),
    #: units as ``mean_state`` (positions 0).
    orbit: np.ndarray


def schedule_linear_models(config: Mapping[str, Any] | None = None) -> list[ScheduleLinearModel]:
    """The linear model about every trim of the cruise env's schedule (``config``: a nested
    env configuration; the default cruise env's by default)."""
    from .analyses.linear import averaged_jacobians, env_hover
    from .names import STATE_NAMES, action_names

    cfg = _normalised(config)
    plain = {k: v for k, v in cfg.items() if k != "cruise"}
    hover = env_hover(plain)
    steps = hover["steps_per_wingbeat"]
    f_hover = hover["frequency_hz"]
    units = _core.Simulator(hover["config"]).units()
    # the core's own options for the schedule's trims (those the env steps about)
    schedule_trim = _core.task_spec(json.dumps(cfg))["cruise_trim"]
    out = []
    for v in cfg["cruise"]["schedule_speeds_mps"]:
        if v == 0.0:
            toml, start, f = hover["config"], hover["initial_state"], f_hover
            r = hover["trim"]
        else:
            r = _core.trim(
                hover["config"],
                variables=list(schedule_trim["variables"]),
                free_pitch=schedule_trim["free_pitch"],
                steps_per_wingbeat=steps,
                speed_mps=float(v),
            )
            if not r["converged"]:
                raise _core.NotConvergedError(f"forward trim at {v} m/s did not converge")
            toml, start, f = r["config"], np.asarray(r["initial_state"]), float(r["frequency_hz"])
        sim = _core.Simulator(toml)
        sim.state = start
        scale = sim.units()["velocity_mps"] / units["velocity_mps"]
        if not math.isclose(scale, 1.0, rel_tol=1e-12):
            raise ValueError(f"the trim at {v} m/s has another velocity unit ({scale})")
        A, B, _ = averaged_jacobians(sim, steps, env_config=plain, frequency_hz=f)
        orbit = np.asarray(r["orbit_states"])[:-1]
        mean = np.zeros(12)
        mv = r["mean_velocity"]
        mean[:6] = [float(mv[k]) for k in ("u", "v", "w", "p", "q", "r")]
        _, pitch, roll = _core.euler_321_from_quat(orbit[:, 3:7]).T
        mean[7] = float(pitch.mean())
        orbit12 = np.zeros((len(orbit), 12))
        orbit12[:, 0:3] = orbit[:, 7:10] / units["velocity_mps"]
        orbit12[:, 3:6] = orbit[:, 10:13] / units["angular_velocity_radps"]
        orbit12[:, 6] = roll
        orbit12[:, 7] = pitch
        out.append(
            ScheduleLinearModel(
                speed_mps=float(v),
                A=np.asarray(A),
                B=np.asarray(B),
                state_names=tuple(STATE_NAMES),
                action_names=tuple(action_names(cfg["action_set"])),
                mean_state=mean,
                frequency_ratio=f / f_hover,
                orbit=orbit12,
            )
        )
    return out


class CruiseOpenLoop:
    """The zero action: the trim schedule at the command."""

    name = "open_loop"

    def __init__(self, action_dim: int) -> None:
        self.action_dim = int(action_dim)

    def act(self, obs: np.ndarray) -> np.ndarray:
        o = np.atleast_2d(obs)
        return np.zeros((o.shape[0], self.action_dim), dtype=np.float32)

    def reset(self) -> None:
        pass


class ScheduledLQRController:
    """Gain-scheduled LQR: ``a = clip(−K(V) (x − x̄(V)), −1, 1)`` with ``V`` the observed
    command, ``K(V)`` and the operating point ``x̄(V)`` (the trim orbit's wingbeat-mean
    states) linear in ``V`` between the schedule's trims (held beyond its ends).

    Build it with :meth:`from_env_config`; ``Q`` (default Bryson's rule with the hover
    LQR's scales) and ``R`` (default identity) as for :meth:`LQRController.design`."""

    name = "scheduled_lqr"

    def __init__(
        self,
        speeds_mps: Sequence[float],
        gains: Sequence[np.ndarray],
        operating_points: Sequence[np.ndarray],
        obs_names: Sequence[str],
        velocity_unit_mps: float,
        designs: Sequence[LQRController] = (),
        velocity_error_limit: float | None = None,
        orbits: Sequence[np.ndarray] | None = None,
    ) -> None:
        self.velocity_error_limit = velocity_error_limit
        #: per speed the orbit's states at evenly spaced phases (None: the means)
        self.orbits = None if orbits is None else np.stack([np.asarray(o, float) for o in orbits])
        self.speeds = np.asarray(speeds_mps, dtype=np.float64)
        self.gains = np.stack([np.asarray(k, float) for k in gains])
        self.points = np.stack([np.asarray(x, float) for x in operating_points])
        self.obs_names = list(obs_names)
        self.velocity_unit_mps = float(velocity_unit_mps)
        self.designs = list(designs)
        self.action_dim = self.gains.shape[1]
        self._command = self.obs_names.index("speed_command")
        self._sin = self.obs_names.index("sin_phase")
        self._cos = self.obs_names.index("cos_phase")

    @classmethod
    def from_env_config(
        cls,
        config: Mapping[str, Any] | None = None,
        Q: Any = None,
        R: Any = None,
        *,
        reference: str = "orbit",
        velocity_error_limit: float | None = None,
    ) -> ScheduledLQRController:
        """The schedule's LQR of the cruise env ``config`` (nested; default: the default
        cruise env's). ``reference="orbit"`` feeds back the deviation from the trim orbits
        at the observed wingbeat phase (interpolated in speed), ``"mean"`` from their
        wingbeat means; ``velocity_error_limit`` (U) clips the u and w deviations."""
        if reference not in ("orbit", "mean"):
            raise ValueError(f"reference must be 'orbit' or 'mean', got {reference!r}")
        from .cruise import CRUISE_OBS_NAMES
        from .names import obs_names_for

        cfg = _normalised(config)
        dt_hover = control_period_wingbeats({k: v for k, v in cfg.items() if k != "cruise"})
        models = schedule_linear_models(cfg)
        obs_names = [*obs_names_for(list(models[0].action_names)), *CRUISE_OBS_NAMES]
        gains, points, designs, orbits = [], [], [], []
        keep = [models[0].state_names.index(s) for s in CRUISE_LQR_STATES]
        for m in models:
            design = LQRController.design(
                m,
                Q,
                R,
                dt_hover * m.frequency_ratio,
                states=CRUISE_LQR_STATES,
                obs_names=obs_names,
            )
            gains.append(design.K)
            points.append(m.mean_state[keep])
            orbits.append(m.orbit[:, keep])
            designs.append(design)
        unit = _core.Simulator(json.dumps(cfg["model"])).units()["velocity_mps"]
        return cls(
            [m.speed_mps for m in models],
            gains,
            points,
            obs_names,
            unit,
            designs,
            velocity_error_limit=velocity_error_limit,
            orbits=orbits if reference == "orbit" else None,
        )

    def _interp(
        self, v: np.ndarray, phase: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        s = self.speeds
        x = np.clip(v, s[0], s[-1])
        j = np.clip(np.searchsorted(s, x, side="right"), 1, len(s) - 1)
        w = ((x - s[j - 1]) / (s[j] - s[j - 1]))[:, None]
        K = self.gains[j - 1] + w[:, :, None] * (self.gains[j] - self.gains[j - 1])
        if self.orbits is None or phase is None:
            a, b = self.points[j - 1], self.points[j]
        else:
            n = self.orbits.shape[1]
            k = np.rint(np.mod(phase, 2 * math.pi) / (2 * math.pi) * n).astype(int) % n
            a, b = self.orbits[j - 1, k], self.orbits[j, k]
        return K, a + w * (b - a)

    def act(self, obs: np.ndarray) -> np.ndarray:
        from .controllers import states_from_obs

        o = np.atleast_2d(np.asarray(obs, dtype=np.float64))
        v = o[:, self._command] * self.velocity_unit_mps
        phase = np.arctan2(o[:, self._sin], o[:, self._cos])
        K, xr = self._interp(v, phase)
        x = states_from_obs(o, CRUISE_LQR_STATES, self.obs_names)
        dx = x - xr
        yaw = CRUISE_LQR_STATES.index("yaw")
        dx[:, yaw] = (dx[:, yaw] + math.pi) % (2 * math.pi) - math.pi
        if self.velocity_error_limit is not None:
            lim = self.velocity_error_limit
            for j in (0, 2):  # u, w
                dx[:, j] = np.clip(dx[:, j], -lim, lim)
        a = -np.einsum("nij,nj->ni", K, dx)
        return np.clip(a, -1.0, 1.0).astype(np.float32)

    def reset(self) -> None:
        pass


# --------------------------------------------------------------------------------------
# evaluation

#: The evaluation's gust levels and seeds (each seed its own command profile; 32 per level
#: resolve survival to 1/32).
EVAL_GUSTS: tuple[str, ...] = ("none", "moderate")
EVAL_SEEDS: tuple[int, ...] = tuple(range(1000, 1032))


def run_cruise_episodes(
    act: Callable[[np.ndarray], np.ndarray],
    config: Mapping[str, Any] | None,
    seeds: Sequence[int],
    gust: str,
    on_step: Callable[[], None] | None = None,
) -> dict[str, Any]:
    """One episode per seed on the vector env (one env per seed, no autoreset past the
    first end): per episode the forward-velocity tracking error (inertial forward velocity
    less the command, every control step while alive), whether it survived to the time
    limit and how it ended. ``on_step`` is called after every vector step (a progress
    bar)."""
    from .cruise import HawkmothCruiseVectorEnv

    cfg = dict(config or {})
    cfg["gust"] = gust
    n = len(seeds)
    env = HawkmothCruiseVectorEnv(n, config=cfg)
    try:
        obs, _ = env.reset(seed=[int(s) for s in seeds])
        names = list(env.obs_names) if hasattr(env, "obs_names") else None
        unit = _core.Simulator(json.dumps(env.get_attr("config")[0]["model"])).units()[
            "velocity_mps"
        ]
        if names is None:
            names = list(env.get_attr("obs_names")[0])
        i_cmd, i_err = names.index("speed_command"), names.index("velocity_error_x")
        alive = np.ones(n, dtype=bool)
        sq = np.zeros(n)
        count = np.zeros(n)
        errors: list[list[float]] = [[] for _ in range(n)]
        survived = np.zeros(n, dtype=bool)
        reasons = [""] * n
        steps = np.zeros(n, dtype=int)
        while alive.any():
            a = act(obs)
            obs, _, term, trunc, info = env.step(a)
            if on_step is not None:
                on_step()
            err = obs[:, i_err].astype(np.float64) * unit
            for i in np.flatnonzero(alive):
                ended = bool(term[i] or trunc[i])
                if not ended:
                    sq[i] += err[i] ** 2
                    count[i] += 1
                    errors[i].append(float(err[i]))
                    steps[i] += 1
                else:
                    code = int(np.asarray(info["termination_reason"])[i])
                    reasons[i] = _core.TERMINATION_REASONS[code]
                    survived[i] = bool(trunc[i]) and not bool(term[i])
                    steps[i] += 1
                    alive[i] = False
        del i_cmd
    finally:
        env.close()
    rms = np.sqrt(sq / np.maximum(count, 1))
    return {
        "rms_speed_error_mps": rms.tolist(),
        "survived": survived.tolist(),
        "ended_by": reasons,
        "control_steps": steps.tolist(),
        "speed_errors_mps": errors,
    }


def common_horizon_rms(
    errors: Sequence[Sequence[float]], reference: Sequence[Sequence[float]]
) -> tuple[float, float]:
    """The mean over episodes of the RMS forward-velocity error (m/s) of a controller and
    of a reference controller on the same scenarios, each episode's RMS taken over the
    control steps *both* flew (the shorter flight's). The plain RMS over each controller's
    own flight favours a controller that falls early: its error never grows past the first
    wingbeats; over a common horizon both are judged on the same stretch of the same
    command and gusts. Episodes that neither flew a step of count as 0 for both."""
    own, ref = [], []
    for e, r in zip(errors, reference, strict=True):
        k = min(len(e), len(r))
        own.append(math.sqrt(float(np.mean(np.square(e[:k])))) if k else 0.0)
        ref.append(math.sqrt(float(np.mean(np.square(r[:k])))) if k else 0.0)
    return float(np.mean(own)), float(np.mean(ref))


def evaluate_cruise(
    controllers: Mapping[str, Callable[[np.ndarray], np.ndarray]],
    config: Mapping[str, Any] | None = None,
    gusts: Sequence[str] = EVAL_GUSTS,
    seeds: Sequence[int] = EVAL_SEEDS,
    progress: bool = False,
    reference: str | None = "ppo",
) -> dict[str, Any]:
    """Every controller (``name -> act(obs)``) on every gust level × seed: per controller
    and level the mean over episodes of the RMS forward-velocity error (m/s, over each
    episode's control steps while alive), the survival fraction and count, the mean
    wingbeats flown (hover wingbeats: control steps × the control period), and the
    episodes. When ``reference`` names one of the controllers, every other controller's
    rows add ``common_horizon``: its RMS and the reference's over the steps both flew in
    each episode (:func:`common_horizon_rms`), the fair comparison when one falls early.
    ``progress``: a bar on stderr over the vector steps (at most the time limit's per
    controller and level)."""
    cfg = _normalised(config)
    dt = control_period_wingbeats({k: v for k, v in cfg.items() if k != "cruise"})
    per_level = math.ceil(cfg["termination"]["max_wingbeats"] / dt)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        total = len(controllers) * len(gusts) * per_level
        bar = tqdm(total=total, desc="evaluate cruise", unit="step", leave=False)
    table: dict[str, Any] = {}
    try:
        for name, act in controllers.items():
            table[name] = {}
            for g in gusts:
                done = [0]

                def tick(done: list[int] = done) -> None:
                    done[0] += 1
                    if bar is not None:
                        bar.update(1)

                r = run_cruise_episodes(act, config, seeds, g, on_step=tick)
                if bar is not None and done[0] < per_level:  # all ended before the limit
                    bar.update(per_level - done[0])
                table[name][g] = {
                    "rms_speed_error_mps": float(np.mean(r["rms_speed_error_mps"])),
                    "survival": float(np.mean(r["survived"])),
                    "survived": int(np.sum(r["survived"])),
                    "mean_wingbeats_flown": float(np.mean(r["control_steps"]) * dt),
                    "episodes": r,
                }
    finally:
        if bar is not None:
            bar.close()
    errors = {
        name: {g: table[name][g]["episodes"].pop("speed_errors_mps") for g in gusts}
        for name in table
    }
    if reference in table:
        for name in table:
            if name == reference:
                continue
            for g in gusts:
                own, ref = common_horizon_rms(errors[name][g], errors[reference][g])
                table[name][g]["common_horizon"] = {
                    "reference": reference,
                    "rms_speed_error_mps": own,
                    "reference_rms_speed_error_mps": ref,
                }
    return {
        "gusts": list(gusts),
        "seeds": [int(s) for s in seeds],
        "max_wingbeats": float(cfg["termination"]["max_wingbeats"]),
        "control_period_wingbeats": float(dt),
        "table": table,
    }


__all__ = [
    "CRUISE_LQR_STATES",
    "DEFAULT_STATE_SCALES",
    "CruiseOpenLoop",
    "ScheduleLinearModel",
    "ScheduledLQRController",
    "common_horizon_rms",
    "evaluate_cruise",
    "run_cruise_episodes",
    "schedule_linear_models",
]
