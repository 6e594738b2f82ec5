"""Hover controllers with one protocol: ``act(obs_batch) -> actions`` and ``reset()``.

Each maps observations ``(N, obs_dim)`` of ``HawkmothHover-v0`` onto normalised actions
``(N, action_dim)`` in ``[-1, 1]``: :class:`OpenLoopController` (zero actions),
:class:`PPOController` (a saved stable-baselines3 policy with its observation
normalisation, deterministic), :class:`LinearFeedbackController` and :class:`LQRController`
(a discrete LQR on the cycle-averaged model; :func:`solve_dare` wraps
``scipy.linalg.solve_discrete_are`` with checks), on the state :func:`states_from_obs`
reconstructs from the observation (what a controller sees: with sensor noise or latency
configured, not the true state, which the core's step info reports as ``linear_state``).
The reconstruction (which observation gives which state, the Euler convention) and the
comparison: docs/analyses.md, sections 5 and 7.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
import scipy.linalg

from ._core import task_spec
from .analyses.linear import cycle_averaged_model, discretize_zoh
from .errors import RiccatiError
from .names import ACTION_NAMES, BASE_OBS_NAMES, STATE_NAMES, action_sets_of_dim, obs_names_for

BASE_OBS_DIM = len(BASE_OBS_NAMES)


def _action_names_of_dim(m: int) -> list[str]:
    """The action names of the one action set with ``m`` actions; for a dimension two
    sets share (9: extended, abdomen) or none has, the indices ``"0"`` … ``"m-1"`` (pass
    the names, or ``obs_names``, to say which set)."""
    sets = action_sets_of_dim(m)
    if len(sets) == 1:
        return list(ACTION_NAMES[sets[0]])
    return [str(i) for i in range(m)]


_ALIASES = {
    "phi": "roll",
    "theta": "pitch",
    "psi": "yaw",
    "heading": "yaw",
    "x": "X",
    "y": "Y",
    "z": "Z",
}

#: Bryson's-rule default scales of the LQR weights: the largest acceptable excursion of
#: each state (table N units) — Q = diag(1/scale²). Actions are normalised, R = I.
DEFAULT_STATE_SCALES: dict[str, float] = {
    "u": 0.05,
    "v": 0.05,
    "w": 0.05,
    "p": 0.01,
    "q": 0.01,
    "r": 0.01,
    "roll": 0.1,
    "pitch": 0.1,
    "yaw": 0.5,
    "X": 0.5,
    "Y": 0.5,
    "Z": 0.5,
}


@runtime_checkable
class Controller(Protocol):
    """What every hover controller provides."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions ``(N, action_dim)`` in [−1, 1] for observations ``(N, obs_dim)``."""
        ...

    def reset(self) -> None:
        """Forgets any internal state (called at the start of a batch of episodes)."""
        ...


def _as_batch(obs: np.ndarray) -> np.ndarray:
    a = np.asarray(obs)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2:
        raise ValueError(f"expected observations of shape (N, obs_dim), got {a.shape}")
    return a


def canonical_state_name(name: str) -> str:
    """The canonical name of a state (``phi`` → ``roll``, ``x`` → ``X``, ...)."""
    return _ALIASES.get(name, name)


def states_from_obs(
    obs: np.ndarray,
    state_names: Sequence[str] = STATE_NAMES,
    obs_names: Sequence[str] = BASE_OBS_NAMES,
) -> np.ndarray:
    """The state vectors ``(N, len(state_names))`` (float64) behind observations ``(N, ·)``.

    See the module docstring for how each state is obtained. Raises ``KeyError`` for a
    state that the observation does not determine (e.g. the wingbeat phase).
    """
    o = _as_batch(obs).astype(np.float64, copy=False)
    col = {n: i for i, n in enumerate(obs_names)}

    def c(name: str) -> np.ndarray:
        return o[:, col[name]]

    out = np.empty((o.shape[0], len(state_names)))
    for j, raw in enumerate(state_names):
        name = canonical_state_name(raw)
        if name in ("u", "v", "w", "p", "q", "r"):
            out[:, j] = c(name)
        elif name == "roll":
            out[:, j] = np.arctan2(c("gravity_y"), c("gravity_z"))
        elif name == "pitch":
            out[:, j] = np.arctan2(-c("gravity_x"), np.hypot(c("gravity_y"), c("gravity_z")))
        elif name == "yaw":
            out[:, j] = np.arctan2(c("sin_heading"), c("cos_heading"))
        elif name in ("X", "Y", "Z"):
            out[:, j] = c("error_" + name.lower())
        elif raw in col:  # any observation entry by name, e.g. previous_frequency
            out[:, j] = c(raw)
        else:
            raise KeyError(f"state {raw!r} cannot be obtained from the observation")
    return out


def action_dim_of(obs: np.ndarray) -> int:
    """Action dimension implied by an observation width (16 + previous action)."""
    d = _as_batch(obs).shape[1] - BASE_OBS_DIM
    if d < 1:
        raise ValueError(f"observation width {d + BASE_OBS_DIM} is too small")
    return d


# --------------------------------------------------------------------------------------
# open loop


class OpenLoopController:
    """Zero actions: the trimmed hover kinematics with no feedback."""

    name = "open-loop"

    def __init__(self, action_dim: int | None = None) -> None:
        self.action_dim = action_dim
        #: Env options this controller needs (none).
        self.env_overrides: dict[str, Any] = {}

    def act(self, obs: np.ndarray) -> np.ndarray:
        o = _as_batch(obs)
        m = self.action_dim if self.action_dim is not None else action_dim_of(o)
        return np.zeros((o.shape[0], m), dtype=np.float32)

    def reset(self) -> None:
        pass


# --------------------------------------------------------------------------------------
# linear feedback, LQR


class PeriodicReference:
    """The hover orbit's states as a function of the wingbeat phase (periodic, linear
    interpolation): the operating point of a linear controller sampled at any phase.

    ``phases`` (P,) in [0, 2π), increasing; ``states`` (P, n) over ``state_names``.
    """

    def __init__(
        self, phases: np.ndarray, states: np.ndarray, state_names: Sequence[str] = STATE_NAMES
    ) -> None:
        ph = np.mod(np.asarray(phases, dtype=np.float64), 2 * math.pi)
        order = np.argsort(ph)
        self.phases = ph[order]
        self.states = np.asarray(states, dtype=np.float64)[order]
        self.state_names = [canonical_state_name(s) for s in state_names]
        if self.states.shape != (len(self.phases), len(self.state_names)):
            raise ValueError("states must be (len(phases), len(state_names))")

    def select(self, state_names: Sequence[str]) -> PeriodicReference:
        """The reference over ``state_names`` (0 for a name it does not hold, e.g. the
        previous actions: the orbit's action is zero)."""
        names = [canonical_state_name(s) for s in state_names]
        cols = np.zeros((len(self.phases), len(names)))
        for j, s in enumerate(names):
            if s in self.state_names:
                cols[:, j] = self.states[:, self.state_names.index(s)]
        return PeriodicReference(self.phases, cols, names)

    def __call__(self, phase: np.ndarray) -> np.ndarray:
        """States ``(N, n)`` at the phases ``(N,)`` (rad)."""
        ph = np.asarray(phase, dtype=np.float64).reshape(-1)
        if len(self.phases) == 1:
            return np.repeat(self.states, ph.shape[0], axis=0)
        return np.stack(
            [
                np.interp(ph, self.phases, self.states[:, j], period=2 * math.pi)
                for j in range(self.states.shape[1])
            ],
            axis=1,
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "phases": self.phases.tolist(),
            "states": self.states.tolist(),
            "state_names": self.state_names,
        }


def periodic_reference(
    env_overrides: Mapping[str, Any] | None = None, samples_per_wingbeat: int | None = None
) -> PeriodicReference:
    """The env's hover orbit (zero action, calm air) over its first wingbeat, sampled at
    every RK4 step (or ``samples_per_wingbeat`` points), as a :class:`PeriodicReference`
    over :data:`STATE_NAMES`. Position and heading are relative to the start of the
    wingbeat (the orbit's slow drift is not part of the reference)."""
    from ._core import BatchEnv
    from .config import build_config

    ov = {k: v for k, v in dict(env_overrides or {}).items() if k not in ("control_period",)}
    ov.update(gust="none", sensor_noise=0.0, latency_wingbeats=0.0, max_wingbeats=3.0)
    cfg = json.loads(build_config(None, **ov))
    n = int(cfg["model"]["integration"]["steps_per_wingbeat"])
    k = 1 if samples_per_wingbeat is None else max(1, n // int(samples_per_wingbeat))
    core = BatchEnv([build_config(None, **ov, control_period=k)], [0], threads=1, autoreset=False)
    obs = core.reset([0])
    names = core.obs_names()
    zeros = np.zeros((1, core.action_dim))
    rows = [obs[0]]
    for _ in range(n // k - 1):
        obs = core.step(zeros)[0]
        rows.append(obs[0])
    o = np.array(rows)
    x = states_from_obs(o, STATE_NAMES, names)
    col = {c: i for i, c in enumerate(names)}
    phase = np.arctan2(o[:, col["sin_phase"]], o[:, col["cos_phase"]])
    return PeriodicReference(phase, x, STATE_NAMES)


class LinearFeedbackController:
    """``a = clip(a_ref − K (x − x_ref), −1, 1)`` on the states of :func:`states_from_obs`.

    ``K`` is ``(action_dim, len(state_names))``; ``x_ref`` and ``a_ref`` (default 0) are
    the operating point: ``x_ref`` a constant vector (default 0: level, at rest, on
    target) or a :class:`PeriodicReference` — the hover orbit at the observed wingbeat
    phase, so the within-wingbeat oscillation of the orbit is not fed back as an error.
    A yaw error is wrapped to [−π, π].
    """

    name = "linear"

    def __init__(
        self,
        K: np.ndarray,
        state_names: Sequence[str] = STATE_NAMES,
        *,
        x_ref: np.ndarray | PeriodicReference | None = None,
        a_ref: np.ndarray | None = None,
        obs_names: Sequence[str] | None = None,
        clip: float = 1.0,
        env_overrides: Mapping[str, Any] | None = None,
    ) -> None:
        K = np.atleast_2d(np.asarray(K, dtype=np.float64))
        self.state_names = [canonical_state_name(s) for s in state_names]
        if K.shape[1] != len(self.state_names):
            raise ValueError(
                f"K has {K.shape[1]} columns but there are {len(self.state_names)} states"
            )
        if not np.all(np.isfinite(K)):
            raise ValueError("K must be finite")
        self.K = K
        self.action_dim = K.shape[0]
        n = len(self.state_names)
        if isinstance(x_ref, PeriodicReference):
            self.x_ref: np.ndarray | PeriodicReference = x_ref.select(self.state_names)
        else:
            self.x_ref = np.zeros(n) if x_ref is None else np.asarray(x_ref, float).reshape(n)
        m = self.action_dim
        self.a_ref = np.zeros(m) if a_ref is None else np.asarray(a_ref, float).reshape(m)
        if obs_names is None:  # the env's names for this action dimension
            sets = action_sets_of_dim(m)
            if len(sets) != 1:
                raise ValueError(
                    f"{m} actions do not name one action set ({', '.join(sets) or 'none'}): "
                    "pass obs_names (e.g. names.obs_names_for(ACTION_NAMES[action_set]))"
                )
            obs_names = obs_names_for(ACTION_NAMES[sets[0]])
        self.obs_names = list(obs_names)
        self.clip = float(clip)
        self.env_overrides: dict[str, Any] = dict(env_overrides or {})
        self._yaw = [i for i, s in enumerate(self.state_names) if s == "yaw"]
        # the observation must determine every state: fail now, not in the first act()
        states_from_obs(np.zeros((1, len(self.obs_names))), self.state_names, self.obs_names)

    def state_error(self, obs: np.ndarray) -> np.ndarray:
        """``x − x_ref`` ``(N, n)`` for observations ``(N, obs_dim)``."""
        o = _as_batch(obs)
        x = states_from_obs(o, self.state_names, self.obs_names)
        if isinstance(self.x_ref, PeriodicReference):
            col = {c: i for i, c in enumerate(self.obs_names)}
            phase = np.arctan2(o[:, col["sin_phase"]], o[:, col["cos_phase"]])
            dx = x - self.x_ref(phase.astype(np.float64))
        else:
            dx = x - self.x_ref
        for i in self._yaw:
            dx[:, i] = (dx[:, i] + math.pi) % (2 * math.pi) - math.pi
        return dx

    def act(self, obs: np.ndarray) -> np.ndarray:
        a = self.a_ref - self.state_error(obs) @ self.K.T
        return np.clip(a, -self.clip, self.clip).astype(np.float32)

    def reset(self) -> None:
        pass


def _weight_matrix(
    spec: Any, names: Sequence[str], default_diag: np.ndarray, what: str
) -> np.ndarray:
    """A weight matrix from None (default), a scalar, a diagonal, a matrix, or a dict of
    per-name diagonal weights (others default)."""
    n = len(names)
    if spec is None:
        return np.diag(default_diag)
    if isinstance(spec, Mapping):
        d = default_diag.copy()
        canon = [canonical_state_name(s) for s in names]
        for key, value in spec.items():
            k = canonical_state_name(key)
            if k not in canon:
                raise KeyError(f"{what}: unknown name {key!r} (have {list(names)})")
            d[canon.index(k)] = float(value)
        return np.diag(d)
    a = np.asarray(spec, dtype=np.float64)
    if a.ndim == 0:
        return float(a) * np.eye(n)
    if a.ndim == 1:
        if a.shape != (n,):
            raise ValueError(f"{what}: expected {n} diagonal weights, got {a.shape[0]}")
        return np.diag(a)
    if a.shape != (n, n):
        raise ValueError(f"{what}: expected a {n}×{n} matrix, got {a.shape}")
    return 0.5 * (a + a.T)


def solve_dare(
    A: np.ndarray,
    B: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray,
    *,
    residual_tol: float = 1e-7,
) -> np.ndarray:
    """The stabilising solution X of the discrete algebraic Riccati equation

    ``X = Aᵀ X A − Aᵀ X B (R + Bᵀ X B)⁻¹ Bᵀ X A + Q``

    by ``scipy.linalg.solve_discrete_are`` (the generalised Schur method on the balanced
    symplectic pencil), after checking the inputs (shapes, finite, Q symmetric positive
    semi-definite, R symmetric positive definite; both symmetrised).

    Checks the Riccati residual (relative, ``residual_tol``) and that the closed loop
    ``A − B K`` is stable (spectral radius < 1); raises :class:`RiccatiError` otherwise
    and when scipy finds no finite solution.
    """
    A = np.atleast_2d(np.asarray(A, dtype=np.float64))
    B = np.asarray(B, dtype=np.float64)
    if B.ndim == 1:
        B = B[:, None]
    B = np.atleast_2d(B)
    Q = np.atleast_2d(np.asarray(Q, dtype=np.float64))
    R = np.atleast_2d(np.asarray(R, dtype=np.float64))
    n, m = B.shape
    if A.shape != (n, n) or Q.shape != (n, n) or R.shape != (m, m):
        raise ValueError(f"inconsistent shapes: A {A.shape}, B {B.shape}, Q {Q.shape}, R {R.shape}")
    for name, M in (("A", A), ("B", B), ("Q", Q), ("R", R)):
        if not np.all(np.isfinite(M)):
            raise ValueError(f"{name} must be finite")
    Q = 0.5 * (Q + Q.T)
    R = 0.5 * (R + R.T)
    if np.min(np.linalg.eigvalsh(Q)) < -1e-12 * max(1.0, np.abs(Q).max()):
        raise ValueError("Q must be symmetric positive semi-definite")
    try:
        np.linalg.cholesky(R)
    except np.linalg.LinAlgError as err:
        raise ValueError("R must be symmetric positive definite") from err

    def fail(reason: str) -> RiccatiError:
        e = RiccatiError(f"discrete Riccati equation: {reason}")
        e.analysis, e.reason = "riccati", reason
        return e

    try:
        X = scipy.linalg.solve_discrete_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as err:
        raise fail(
            f"no stabilising solution ({err}; is (A, B) stabilisable and (A, Q^1/2) "
            "detectable? a neutral, uncontrollable state with a weight in Q has none)"
        ) from err
    X = 0.5 * (X + X.T)
    S = R + B.T @ X @ B
    K = np.linalg.solve(S, B.T @ X @ A)
    resid = A.T @ X @ A - A.T @ X @ B @ K + Q - X
    scale = max(1.0, float(np.linalg.norm(X, 1)))
    if not np.all(np.isfinite(X)) or np.linalg.norm(resid, 1) > residual_tol * scale:
        raise fail(f"residual {np.linalg.norm(resid, 1) / scale:.2e} too large")
    rho = float(np.max(np.abs(np.linalg.eigvals(A - B @ K)))) if n else 0.0
    if not rho < 1.0:
        raise fail(f"the solution is not stabilising (spectral radius {rho:.6f})")
    return X


def _discretize(linear_model: Any, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Ad, Bd)`` of ``linear_model`` over ``h`` wingbeats: its own ``discretize`` where it
    has one (the cycle-averaged model's), else the zero-order hold of its ``A``, ``B``."""
    if hasattr(linear_model, "discretize"):
        Ah, Bh = linear_model.discretize(h)
        return np.asarray(Ah, float), np.asarray(Bh, float)
    A = np.asarray(linear_model.A, dtype=np.float64)
    return discretize_zoh(A, np.asarray(linear_model.B, dtype=np.float64), h)


def dlqr(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, **kwargs: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Discrete LQR: the gain K (``a = −K x``), the Riccati solution X and the closed-loop
    eigenvalues of ``A − B K``."""
    A = np.atleast_2d(np.asarray(A, dtype=np.float64))
    B = np.asarray(B, dtype=np.float64)
    B = B[:, None] if B.ndim == 1 else np.atleast_2d(B)
    R = np.atleast_2d(np.asarray(R, dtype=np.float64))
    X = solve_dare(A, B, Q, R, **kwargs)
    K = np.linalg.solve(R + B.T @ X @ B, B.T @ X @ A)
    return K, X, np.linalg.eigvals(A - B @ K)


def control_period_wingbeats(env_config: Mapping[str, Any]) -> float:
    """The control period of an env config (a nested dict, defaults filled in by the
    core), in wingbeats: the core's ``task_spec``."""
    return float(task_spec(json.dumps(dict(env_config)))["control_period_wingbeats"])


class LQRController(LinearFeedbackController):
    """A :class:`LinearFeedbackController` whose gain is a discrete LQR design.

    Build it with :meth:`design` from a linear model (fields ``state_names``,
    ``action_names``, ``A`` (n×n, per wingbeat), ``B`` (n×m, per unit normalised action),
    method ``discretize(dt_wingbeats) -> (Ad, Bd)``), or with :meth:`from_env_config`,
    which asks ``hawkmoth_gym.analyses.linear.cycle_averaged_model`` for the model.
    """

    name = "lqr"

    def __init__(self, K: np.ndarray, state_names: Sequence[str], **kwargs: Any) -> None:
        self.design_info: dict[str, Any] = kwargs.pop("design_info", {})
        super().__init__(K, state_names, **kwargs)

    @classmethod
    def design(
        cls,
        linear_model: Any,
        Q: Any = None,
        R: Any = None,
        dt: float = 0.5,
        *,
        states: Sequence[str] | None = None,
        blend_fraction: float | None = None,
        **kwargs: Any,
    ) -> LQRController:
        """Discrete LQR on ``linear_model`` discretised over ``dt`` wingbeats (the
        control period; zero-order hold).

        ``Q``: None (Bryson's rule with :data:`DEFAULT_STATE_SCALES`), a scalar, the
        diagonal, a matrix, or ``{state: weight}`` (others default); ``R`` likewise over
        the actions (default identity). ``states`` restricts the design to a subset of the
        model's states (e.g. to leave out neutral, uncontrollable ones).

        ``blend_fraction`` (the env's, e.g. 0.5): the env blends each new action in over
        that fraction of the control period, so during the first ≈ half of the blend the
        previous action still acts. The model is then augmented with the previous actions
        (observed as ``previous_*``): ``x⁺ = A_d x + B₀ a + B₁ a_prev``, ``a_prev⁺ = a``
        with the switch at ``δ = blend_fraction·dt/2`` — ``B₁ = e^{A(dt−δ)} Γ(δ)``,
        ``B₀ = Γ(dt − δ)`` — and the gain feeds back on them too (weight 0 in Q by
        default). None: no augmentation.

        Other keywords go to :class:`LinearFeedbackController` (``x_ref``, ``obs_names``,
        ``env_overrides``).
        """
        names = [canonical_state_name(s) for s in linear_model.state_names]

        def disc(h: float) -> tuple[np.ndarray, np.ndarray]:
            return _discretize(linear_model, h)

        if blend_fraction:
            if not 0.0 < blend_fraction <= 1.0:
                raise ValueError(f"blend_fraction must lie in (0, 1], got {blend_fraction}")
            delta = 0.5 * blend_fraction * dt
            E1, G1 = disc(dt - delta)
            E2, G2 = disc(delta)
            Ad, B0, B1 = E1 @ E2, G1, E1 @ G2
        else:
            Ad, B0 = disc(dt)
            B1 = None
        if states is not None:
            keep = [names.index(canonical_state_name(s)) for s in states]
            Ad, B0 = Ad[np.ix_(keep, keep)], B0[keep]
            B1 = None if B1 is None else B1[keep]
            names = [names[i] for i in keep]
        m = B0.shape[1]
        if hasattr(linear_model, "action_names"):
            action_names = [str(a) for a in linear_model.action_names]
        else:
            action_names = _action_names_of_dim(m)
        default_q = [1.0 / DEFAULT_STATE_SCALES.get(s, 1.0) ** 2 for s in names]
        if B1 is not None:
            n = len(names)
            Aa = np.zeros((n + m, n + m))
            Aa[:n, :n], Aa[:n, n:] = Ad, B1
            Ad, Bd = Aa, np.vstack([B0, np.eye(m)])
            names = names + [f"previous_{a}" for a in action_names]
            default_q += [0.0] * m
        else:
            Bd = B0
        Qm = _weight_matrix(Q, names, np.array(default_q), "Q")
        Rm = _weight_matrix(R, action_names, np.ones(m), "R")
        kwargs.setdefault("obs_names", obs_names_for(action_names))
        K, X, eig = dlqr(Ad, Bd, Qm, Rm)
        info = {
            "dt_wingbeats": dt,
            "blend_fraction": blend_fraction,
            "state_names": names,
            "action_names": action_names,
            "Q": Qm,
            "R": Rm,
            "X": X,
            "Ad": Ad,
            "Bd": Bd,
            "closed_loop_eigenvalues": eig,
            "open_loop_eigenvalues": np.linalg.eigvals(Ad),
            "spectral_radius": float(np.max(np.abs(eig))),
        }
        return cls(K, names, design_info=info, **kwargs)

    @classmethod
    def from_env_config(
        cls,
        env_overrides: Mapping[str, Any] | None = None,
        Q: Any = None,
        R: Any = None,
        *,
        reference: str = "orbit",
        account_for_blend: bool = False,
        linear_model: Any = None,
        **kwargs: Any,
    ) -> LQRController:
        """LQR about hover of the env configured by the keyword overrides
        ``env_overrides`` (as for ``gym.make``; default: the env's default), on the
        cycle-averaged model of ``hawkmoth_gym.analyses.linear`` and at the config's
        control period (default weights: Bryson's rule, R = I). ``account_for_blend``
        augments the model with the previous action for the env's action blend (see
        :meth:`design`); on the evaluation scenarios it did not help, so it is off by
        default. ``reference="orbit"`` feeds back the deviation from the hover orbit at
        the observed phase (:func:`periodic_reference`); ``"zero"`` from rest.
        ``linear_model``: an already built cycle-averaged model of the same env config
        (default: built here)."""
        from .config import build_config

        overrides = dict(env_overrides or {})
        cfg = json.loads(build_config(None, **overrides))
        kwargs.setdefault("env_overrides", overrides)
        if reference == "orbit":
            kwargs.setdefault("x_ref", periodic_reference(overrides))
        elif reference != "zero":
            raise ValueError(f"reference must be 'orbit' or 'zero', got {reference!r}")
        if account_for_blend:
            kwargs.setdefault("blend_fraction", float(cfg["blend_fraction"]))
        model = linear_model if linear_model is not None else cycle_averaged_model(cfg)
        return cls.design(model, Q, R, control_period_wingbeats(cfg), **kwargs)


# --------------------------------------------------------------------------------------
# LQR tracker (flower tracking)

#: Bryson's-rule scale of the tracker's integrated position error, R · wingbeat: an error
#: of 0.5 R held for 20 wingbeats (≈ 0.6 s) costs as much as 0.5 R of position error.
TRACKER_INTEGRAL_SCALE = 10.0
#: Control steps the tracker estimates the flower's velocity over: 1 (trapezoid). Over 2
#: (a wingbeat at the half-stroke control period, Simpson's rule) the estimate is closer
#: to the truth but a step later, and the loop overshoots more (docs/tasks.md).
TRACKER_VELOCITY_WINDOW = 1
_POSITION_STATES = ("X", "Y", "Z")


def euler_rotation(angles: np.ndarray) -> np.ndarray:
    """Body-to-inertial rotation matrices ``(N, 3, 3)`` of 3-2-1 Euler angles
    ``(N, 3)`` = (roll, pitch, yaw), rad."""
    a = np.atleast_2d(np.asarray(angles, dtype=np.float64))
    cf, sf = np.cos(a[:, 0]), np.sin(a[:, 0])
    ct, st = np.cos(a[:, 1]), np.sin(a[:, 1])
    cp, sp = np.cos(a[:, 2]), np.sin(a[:, 2])
    r = np.empty((a.shape[0], 3, 3))
    r[:, 0, 0], r[:, 0, 1], r[:, 0, 2] = ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp
    r[:, 1, 0], r[:, 1, 1], r[:, 1, 2] = ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp
    r[:, 2, 0], r[:, 2, 1], r[:, 2, 2] = -st, sf * ct, cf * ct
    return r


_VELOCITY_STATES = ("u", "v", "w")


class LQRTracker(LinearFeedbackController):
    """The classical tracking baseline for ``HawkmothFlowerTrack-v0``: a discrete LQR on
    the error state of the cycle-averaged model, with the flower's velocity fed forward as
    the velocity reference and integral action on the position error (docs/tasks.md,
    "The LQR tracker").

    The hover :class:`LQRController` regulates ``x − x_orbit`` to zero; in the flower env
    its position slots hold the tracking error, but its velocity slots still hold the
    moth's own velocity, which it damps towards zero — against the flower's motion. The
    tracker regulates the error state instead,

        ``z = (u − u_f, v − v_f, w − w_f, p, q, r, roll, pitch, yaw, e_X, e_Y, e_Z, ∫e)``,

    where ``(u_f, v_f, w_f)`` is the flower's velocity in body axes and ``∫e`` the
    integrated position error (R · wingbeat). The flower's velocity is not observed
    (like the moth, the controller sees only where the flower is relative to itself): it
    is estimated every control step as the moth's own displacement over the step (the
    trapezoid of its inertial velocity deviation from the orbit: the observed body-axes
    velocity deviation rotated by the observed attitude, times the model's U → R per
    wingbeat scale) minus the change of the observed position error, over the step —
    ``ḋ ≈ (Δx_CM − Δe) / Δt``, half a control step late. The first step after
    :meth:`reset` has no previous observation and uses ``ḋ = 0``.

    The gain is one LQR design on the ZOH model augmented with the integrator,
    ``ξ⁺ = ξ + Δt e``; the integrator is frozen in the rows whose action saturates
    (no wind-up). Build it with :meth:`design` or :meth:`from_env_config`. It keeps
    per-row state (previous samples, integrator): call :meth:`reset` at the start of
    each batch of episodes, and ``reset(rows)`` for the rows a vector env autoresets.
    """

    name = "lqr-tracker"

    def __init__(
        self,
        K: np.ndarray,
        state_names: Sequence[str],
        *,
        K_integral: np.ndarray,
        velocity_map: np.ndarray,
        dt_wingbeats: float,
        feed_velocity: bool = True,
        velocity_window: int = TRACKER_VELOCITY_WINDOW,
        design_info: dict[str, Any] | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(K, state_names, **kwargs)
        if velocity_window not in (1, 2):
            raise ValueError(f"velocity_window must be 1 or 2 control steps, got {velocity_window}")
        #: Control steps the flower's velocity is estimated over (1: trapezoid, 2: Simpson).
        self.velocity_window = int(velocity_window)
        self.design_info: dict[str, Any] = dict(design_info or {})
        self.K_integral = np.atleast_2d(np.asarray(K_integral, dtype=np.float64))
        if self.K_integral.shape != (self.action_dim, 3):
            raise ValueError(
                f"K_integral must be ({self.action_dim}, 3), got {self.K_integral.shape}"
            )
        #: ``(3, n)``: inertial velocity (R per wingbeat) of the state deviation.
        self.velocity_map = np.asarray(velocity_map, dtype=np.float64)
        if self.velocity_map.shape != (3, len(self.state_names)):
            raise ValueError("velocity_map must be (3, len(state_names))")
        self.dt = float(dt_wingbeats)
        self.feed_velocity = bool(feed_velocity)
        self._pos = [self.state_names.index(s) for s in _POSITION_STATES]
        self._vel = [self.state_names.index(s) for s in _VELOCITY_STATES]
        # body velocity (U) -> inertial velocity (R / wingbeat): the rotation times this
        # scale (the singular values of the position rows' velocity block, all equal)
        self._speed_scale = float(
            np.mean(np.linalg.svd(self.velocity_map[:, self._vel], compute_uv=False))
        )
        self._att = [self.state_names.index(s) for s in ("roll", "pitch", "yaw")]
        #: The last samples (inertial velocity deviation, position deviation), newest last.
        self._history: list[tuple[np.ndarray, np.ndarray]] = []
        #: Samples recorded per row since its reset.
        self._age: np.ndarray | None = None
        self._xi: np.ndarray | None = None

    @classmethod
    def design(
        cls,
        linear_model: Any,
        Q: Any = None,
        R: Any = None,
        dt: float = 0.5,
        *,
        integral_scale: float | None = TRACKER_INTEGRAL_SCALE,
        feed_velocity: bool = True,
        velocity_window: int = TRACKER_VELOCITY_WINDOW,
        **kwargs: Any,
    ) -> LQRTracker:
        """The tracker on ``linear_model`` (as for :meth:`LQRController.design`: states
        :data:`STATE_NAMES`, ``A`` per wingbeat) discretised over ``dt`` wingbeats.

        ``Q`` and ``R`` as for :meth:`LQRController.design` over the model's states and
        actions (default Bryson's rule, :data:`DEFAULT_STATE_SCALES`; ``R = I``); the
        integrators get ``1 / integral_scale²`` (R · wingbeat; ``None``: no integral
        action). ``feed_velocity=False`` leaves the velocity reference out (then the
        design is the hover LQR plus the integrator). Other keywords go to
        :class:`LinearFeedbackController` (``x_ref``, ``obs_names``, ``env_overrides``).
        """
        names = [canonical_state_name(s) for s in linear_model.state_names]
        missing = [s for s in (*_POSITION_STATES, *_VELOCITY_STATES) if s not in names]
        if missing:
            raise ValueError(f"the tracker needs the states {missing} in the model")
        Ad, Bd = _discretize(linear_model, dt)
        n, m = Bd.shape
        action_names = [
            str(a) for a in getattr(linear_model, "action_names", [])
        ] or _action_names_of_dim(m)
        pos = [names.index(s) for s in _POSITION_STATES]
        default_q = np.array([1.0 / DEFAULT_STATE_SCALES.get(s, 1.0) ** 2 for s in names])
        Qx = _weight_matrix(Q, names, default_q, "Q")
        Rm = _weight_matrix(R, action_names, np.ones(m), "R")
        if integral_scale is not None:
            if not integral_scale > 0:
                raise ValueError(f"integral_scale must be > 0, got {integral_scale}")
            Aa = np.zeros((n + 3, n + 3))
            Aa[:n, :n] = Ad
            Aa[n:, :n][np.arange(3), pos] = dt
            Aa[n:, n:] = np.eye(3)
            Ba = np.vstack([Bd, np.zeros((3, m))])
            Qa = np.zeros((n + 3, n + 3))
            Qa[:n, :n] = Qx
            Qa[n:, n:] = np.eye(3) / integral_scale**2
            K, X, eig = dlqr(Aa, Ba, Qa, Rm)
            Kx, Ki = K[:, :n], K[:, n:]
        else:
            K, X, eig = dlqr(Ad, Bd, Qx, Rm)
            Kx, Ki = K, np.zeros((m, 3))
        kwargs.setdefault("obs_names", obs_names_for(action_names))
        info = {
            "dt_wingbeats": dt,
            "state_names": names,
            "action_names": action_names,
            "integral_scale": integral_scale,
            "feed_velocity": feed_velocity,
            "Q": Qx,
            "R": Rm,
            "X": X,
            "closed_loop_eigenvalues": eig,
            "spectral_radius": float(np.max(np.abs(eig))),
        }
        return cls(
            Kx,
            names,
            K_integral=Ki,
            velocity_map=np.asarray(linear_model.A, dtype=np.float64)[pos, :],
            dt_wingbeats=dt,
            feed_velocity=feed_velocity,
            velocity_window=velocity_window,
            design_info=info,
            **kwargs,
        )

    @classmethod
    def from_env_config(
        cls,
        env_overrides: Mapping[str, Any] | None = None,
        Q: Any = None,
        R: Any = None,
        *,
        linear_model: Any = None,
        **kwargs: Any,
    ) -> LQRTracker:
        """The tracker for the env configured by ``env_overrides`` (keywords as for
        ``gym.make("HawkmothFlowerTrack-v0")``): its cycle-averaged model (or
        ``linear_model``), its control period, the hover orbit at the observed phase as
        the operating point (as :meth:`LQRController.from_env_config`), and the flower
        env's observation names. Other keywords go to :meth:`design`."""
        from .config import build_config
        from .flower import with_flower

        overrides = dict(env_overrides or {})
        tree = with_flower(overrides.pop("config", None), overrides)  # pops a trajectory file
        cfg = json.loads(build_config(tree, **overrides))
        kwargs.setdefault("env_overrides", dict(env_overrides or {}))
        hover = {k: v for k, v in overrides.items() if not k.startswith("flower")}
        kwargs.setdefault("x_ref", periodic_reference(hover))
        if "obs_names" not in kwargs:
            from ._core import BatchEnv

            core = BatchEnv([json.dumps(cfg)], [0], threads=1, autoreset=False)
            kwargs["obs_names"] = list(core.obs_names())
        model = linear_model if linear_model is not None else cycle_averaged_model(cfg)
        return cls.design(model, Q, R, control_period_wingbeats(cfg), **kwargs)

    def flower_velocity(self, obs: np.ndarray, dx: np.ndarray) -> np.ndarray:
        """The flower's estimated velocity in body axes (U) ``(N, 3)`` from the
        observations ``obs``, their state deviations ``dx`` and the samples of the last
        :attr:`velocity_window` steps (zeros in a row without a previous sample since its
        reset); records this one."""
        n = dx.shape[0]
        x = states_from_obs(obs, self.state_names, self.obs_names)
        rot = euler_rotation(x[:, self._att])  # body -> inertial, (N, 3, 3)
        v = self._speed_scale * np.einsum("nij,nj->ni", rot, dx[:, self._vel])
        e = dx[:, self._pos]
        if self._age is None or self._age.shape != (n,):
            self._age, self._history = np.zeros(n, dtype=np.int64), []
        hist = self._history
        age = self._age
        self._history = [*hist, (v, e)][-(self.velocity_window + 1) :]
        self._age = age + 1
        out = np.zeros((n, 3))
        if not self.feed_velocity or not hist:
            return out
        v1, e1 = hist[-1]
        moved = 0.5 * self.dt * (v + v1) - (e - e1)  # Δd = Δx_CM − Δe (trapezoid), R
        rate = moved / self.dt
        if self.velocity_window == 2 and len(hist) >= 2:
            (v2, e2), two = hist[-2], age >= 2
            own = self.dt / 3.0 * (v + 4.0 * v1 + v2)  # Simpson over two steps, R
            rate[two] = ((own - (e - e2)) / (2.0 * self.dt))[two]
        rate[age < 1] = 0.0
        return np.einsum("nji,nj->ni", rot, rate) / self._speed_scale

    def act(self, obs: np.ndarray) -> np.ndarray:
        o = _as_batch(obs)
        dx = self.state_error(o)
        if self._xi is None or self._xi.shape[0] != dx.shape[0]:
            self._xi = np.zeros((dx.shape[0], 3))
            self._history, self._age = [], None
        z = dx.copy()
        z[:, self._vel] -= self.flower_velocity(o, dx)
        a = self.a_ref - z @ self.K.T - self._xi @ self.K_integral.T
        clipped = np.clip(a, -self.clip, self.clip)
        free = np.all(clipped == a, axis=1)
        self._xi[free] += self.dt * dx[free][:, self._pos]
        return clipped.astype(np.float32)

    def reset(self, rows: Any = None) -> None:
        """Forgets the previous samples and the integrator: of every row (``rows=None``),
        or of ``rows`` (indices or a boolean mask, e.g. the environments a vector env
        has just autoreset), whose next step then estimates no flower velocity."""
        if rows is None or self._xi is None or self._age is None:
            self._history, self._age, self._xi = [], None, None
            return
        self._xi[rows] = 0.0
        self._age[rows] = 0


# --------------------------------------------------------------------------------------
# PPO


def _trained_without_normaliser(model_path: Path) -> bool:
    """Whether the ``meta.json`` beside ``model_path`` records ``"vecnormalize": false``."""
    meta = model_path.parent / "meta.json"
    try:
        return json.loads(meta.read_text()).get("vecnormalize", True) is False
    except (OSError, ValueError, AttributeError):
        return False


def _find_beside(model_path: Path, name: str) -> Path | None:
    for d in (model_path.parent, model_path.parent.parent):
        p = d / name
        if p.is_file():
            return p
    return None


class PPOController:
    """A stable-baselines3 policy with the VecNormalize observation statistics it was
    trained with (applied here, never updated); deterministic actions.

    ``normalizer`` is anything with ``normalize_obs(obs)`` (a ``VecNormalize``), or None.
    """

    name = "ppo"

    def __init__(
        self,
        model: Any,
        normalizer: Any = None,
        *,
        deterministic: bool = True,
        env_overrides: Mapping[str, Any] | None = None,
        path: str | None = None,
    ) -> None:
        self.model = model
        self.normalizer = normalizer
        self.deterministic = deterministic
        self.env_overrides: dict[str, Any] = dict(env_overrides or {})
        self.path = path
        self.action_dim = int(model.action_space.shape[0])

    @classmethod
    def load(
        cls,
        path: str | Path,
        *,
        vecnormalize: str | Path | bool | None = None,
        device: str = "cpu",
        deterministic: bool = True,
    ) -> PPOController:
        """Loads ``path`` (a ``model.zip``) and the ``vecnormalize.pkl`` beside it (or
        ``vecnormalize``). Env options of the training (``meta.json`` beside the model or
        one directory up) become :attr:`env_overrides`. A missing ``vecnormalize.pkl``
        is an error unless ``vecnormalize=False`` or the ``meta.json`` beside the model
        records ``"vecnormalize": false`` (a policy trained on raw observations, as
        ``ppo_cruise``)."""
        from .atomic import verify_files
        from .checkpoint import load_model, read_normalizer

        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no saved policy at {path}")
        # finishes an interrupted save; a model and normaliser of different saves (per the
        # manifest hawkmoth train writes beside them) are a CorruptFileError
        verify_files(path.parent)
        model = load_model(path, device=device)
        normalizer = None
        if vecnormalize is None and _trained_without_normaliser(path):
            vecnormalize = False
        if vecnormalize is not False:
            vn_path = (
                Path(vecnormalize)
                if isinstance(vecnormalize, (str, Path))
                else _find_beside(path, "vecnormalize.pkl")
            )
            if vn_path is None or not vn_path.is_file():
                raise FileNotFoundError(
                    f"no vecnormalize.pkl beside {path} (pass vecnormalize=False for a policy "
                    "trained without VecNormalize)"
                )
            # only this model's own statistics file, written by hawkmoth train, checked
            # against the policy's observations (finite, of its shape)
            normalizer = read_normalizer(vn_path, model.observation_space.shape)
            normalizer.training = False
        env_overrides: dict[str, Any] = {}
        meta_path = _find_beside(path, "meta.json")
        if meta_path is not None:
            try:
                meta = json.loads(meta_path.read_text())
                env_overrides = dict(meta.get("config", {}).get("env", {}))
            except (OSError, ValueError):
                env_overrides = {}
        return cls(
            model,
            normalizer,
            deterministic=deterministic,
            env_overrides=env_overrides,
            path=str(path),
        )

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        o = _as_batch(obs).astype(np.float32, copy=False)
        if self.normalizer is None:
            return o
        return np.asarray(self.normalizer.normalize_obs(o), dtype=np.float32)

    def act(self, obs: np.ndarray) -> np.ndarray:
        actions, _ = self.model.predict(self.normalize(obs), deterministic=self.deterministic)
        return np.clip(np.asarray(actions, dtype=np.float32), -1.0, 1.0)

    def reset(self) -> None:
        pass


def make_controller(spec: str, env_overrides: Mapping[str, Any] | None = None) -> Any:
    """A controller from its command-line name: ``open-loop``, ``lqr``, ``ppo`` (the policy
    packaged with hawkmoth_gym, :data:`hawkmoth_gym.resources.POLICY`) or a ``PATH.zip``
    (``env_overrides``: keyword env options the LQR is designed for)."""
    if spec == "ppo":
        from .resources import POLICY

        return PPOController.load(POLICY)
    if spec == "open-loop":
        return OpenLoopController()
    if spec == "lqr":
        return LQRController.from_env_config(env_overrides)
    return PPOController.load(spec)
