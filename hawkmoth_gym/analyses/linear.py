"""The cycle-averaged linear model of hover: ``ẋ = A x + B a`` per wingbeat.

**What it is.** The hover reference is a periodic orbit x*(t) of the fully coupled model
``ẋ = f(x, t, a)`` (period T = one wingbeat, zero action a = 0). The cycle-averaged model
is the first-order averaged linearisation about it,

    A = (1/T) ∫₀ᵀ ∂f/∂x (x*(t), t, 0) dt,      B = (1/T) ∫₀ᵀ ∂f/∂a (x*(t), t, 0) dt,

i.e. the wingbeat mean of the instantaneous Jacobian along the orbit. It is the classical
"stability derivatives from cycle-averaged forces" model of insect flight dynamics, with
the composite (wing + body) inertia, the wings' inertial forces, gravity and the
kinematic relations all inside f (``Simulator.diagnostics()["state_derivative"]`` is the
fully coupled 13-state derivative, so nothing is added by hand). What averaging leaves
out is the periodic part of the Jacobian, whose products over a wingbeat shift the
multipliers; :mod:`.floquet` has the exact linear answer (MODEL.md §7 notes that for a
large, slowly flapping insect Floquet is the proper tool), and its output compares the
two (key ``cycle_averaged``).

**Method.** The orbit is the env's own trimmed hover (``hover.trim = true``, the env's
steps per wingbeat — 40 by default — through the same memoised core trim as the env, so
the orbit start equals the env's reset state). At each of the N RK4 sample instants t_k
of one wingbeat, the state of a simulator sitting on the orbit is replaced by the orbit
state with one state component displaced by ±ε (nondimensional, below), the
instantaneous derivative is read (the body kinematics are thus *frozen* at the displaced
state — the displacement is held constant over the wingbeat, which is what a stability
derivative means), and the state is put back before the simulator steps on. Central
differences, averaged over the N phases (the rectangle rule, spectrally accurate for the
periodic integrand), give A's columns. B's columns likewise, with the wing kinematics
switched at t_k to the modifiers of a ±ε normalised action (``blend_kinematics`` with
zero duration keeps the wingbeat phase continuous, so only the parameters change, e.g.
the flapping rates for a frequency action) and back. Averaging over the 160-step
analysis orbit (``hawkmoth_gym.analyses.trim``, env config with
``model.integration.steps_per_wingbeat = 160``) instead changes A by 0.6 % and B by 0.1 %
of their largest entries and the eigenvalues by ≤ 0.02 per wingbeat
(``tests/test_floquet.py`` checks < 2 %); the env's own orbit is used because the LQR
runs in the env (``tests/test_floquet.py`` also checks that :func:`action_to_kinematics`
reproduces an env control step bit for bit).

**Caveat** (see :mod:`.floquet`): averaging drops the periodic part of the Jacobian,
whose entries swing by several times their mean over a wingbeat (the wings' roll inertia
and the roll damping change through the stroke). The longitudinal modes survive it (the
oscillatory divergence: λ = 0.104 ± 0.361i per wingbeat against the Floquet exponent
0.101 ± 0.353i), the lateral ones do not: the Floquet multipliers have a real lateral
divergence (μ = 1.28, roll–v–p) that the averaged model replaces by a lightly damped
0.68 Hz oscillation (λ = −0.009 ± 0.136i). A controller designed on (A, B) should be
checked on the nonlinear model.

**States** (:data:`STATE_NAMES`, deviations from the orbit, table N units): body-axis
velocities u, v, w (U), angular velocities p, q, r (U/c̄), 3-2-1 Euler angles roll,
pitch, yaw (rad) and inertial position X, Y, Z (R, Z down). The Euler-angle rows use the
exact kinematic relation ``(φ̇, θ̇, ψ̇) = E(φ, θ) (p, q, r)`` at the displaced state (the
same derivative the quaternion carries); the position rows are the inertial velocity.
Time is in wingbeats of the trimmed frequency (``units["time_s"]``), so A is per
wingbeat. **Actions** (:data:`ACTION_NAMES`): the env's normalised actions in [−1, 1],
mapped to wing modifiers by the core's own action mapping (rust/env/actions.rs
``ActionSet::target``, the env's; :func:`action_to_kinematics` reads it): by default
frequency × (1 + 0.1 a), stroke amplitude × (1 + 0.2 a), mean stroke + 15° a, mean
feathering + 15° a (per wing; the ranges come from the env config's ``action_ranges``).
The ``abdomen`` set's last two columns hold the abdomen at pitch / yaw ±15° a relative to
the thorax (:func:`action_to_abdomen`; a held deflection, zero rates, as the wing means
are held).

The Jacobians are computed in the core (``_core.orbit_jacobians`` with the env config:
rust/analysis/sensitivity.rs builds the action columns from the action set and ranges and
runs the columns in parallel, the GIL released); the matrix exponential of the exact
zero-order hold is ``scipy.linalg.expm``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.linalg

from .. import _core, names

#: States of the linear model, in order (table N units; time in wingbeats).
STATE_NAMES = names.STATE_NAMES
#: Unit of each state.
STATE_UNITS: dict[str, str] = {
    **dict.fromkeys(("u", "v", "w"), "U"),
    **dict.fromkeys(("p", "q", "r"), "U/c̄"),
    **dict.fromkeys(("roll", "pitch", "yaw"), "rad"),
    **dict.fromkeys(("X", "Y", "Z"), "R"),
}
#: Longitudinal and lateral states (mirror symmetry decouples them at hover).
LONGITUDINAL: tuple[str, ...] = ("u", "w", "q", "pitch", "X", "Z")
LATERAL: tuple[str, ...] = ("v", "p", "r", "roll", "yaw", "Y")
#: Action names of each env action set, by set (rust/env/actions.rs ``ActionSet::names``).
ACTION_NAMES = names.ACTION_NAMES
#: Finite-difference step of the states, nondimensional (U, U/c̄, rad, R). The Floquet
#: step-size study shows a plateau from 1e-2 to 1e-7; 1e-5 sits in its middle.
STATE_EPSILON = 1e-5
#: Finite-difference step of the normalised actions.
ACTION_EPSILON = 1e-4


def discretize_zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of ``ẋ = A x + B a`` over ``dt`` (A's time
    unit): ``(Ad, Bd)`` from ``expm([[A, B], [0, 0]] dt)``."""
    A = np.asarray(A, dtype=np.float64)
    B = np.asarray(B, dtype=np.float64)
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * dt
    M[:n, n:] = B * dt
    E = scipy.linalg.expm(M)
    return E[:n, :n], E[:n, n:]


def controllability(A: np.ndarray, B: np.ndarray) -> dict[str, Any]:
    """Controllability of ``(A, B)`` by two tests.

    - **Kalman rank** of ``[B, AB, …, A^{n−1}B]`` after balancing each block column to
      unit norm (numerical rank: singular values above ``n·eps·σ_max`` of that matrix).
    - **PBH** (Popov–Belevitch–Hautus): for every eigenvalue λ of A, the smallest singular
      value of ``[A − λI, B]`` relative to ``‖[A, B]‖``; zero means that mode is
      uncontrollable. Robust where the Kalman matrix is ill-conditioned.

    Returns ``rank``, ``n``, ``kalman_singular_values`` (relative), ``pbh_min_relative``
    (the worst mode's relative singular value), ``pbh_per_eigenvalue`` and
    ``controllable`` (full Kalman rank and every PBH value above 1e-9).
    """
    A = np.asarray(A, dtype=np.float64)
    B = np.asarray(B, dtype=np.float64)
    n = A.shape[0]
    blocks = []
    Ak = B.copy()
    for _ in range(n):
        blocks.append(Ak / max(np.linalg.norm(Ak), 1e-300))
        Ak = A @ Ak
    C = np.hstack(blocks)
    sv = np.linalg.svd(C, compute_uv=False)
    tol = max(C.shape) * np.finfo(float).eps * sv[0]
    rank = int(np.sum(sv > tol))
    scale = float(np.linalg.norm(np.hstack([A, B]), 2))
    pbh = []
    for lam in np.linalg.eigvals(A):
        Mx = np.hstack([A - lam * np.eye(n), B.astype(complex)])
        smin = float(np.linalg.svd(Mx, compute_uv=False)[-1])
        pbh.append({"re": float(lam.real), "im": float(lam.imag), "relative": smin / scale})
    worst = min(p["relative"] for p in pbh)
    return {
        "rank": rank,
        "n": n,
        "kalman_singular_values": [float(x / sv[0]) for x in sv],
        "pbh_min_relative": worst,
        "pbh_per_eigenvalue": pbh,
        "controllable": bool(rank == n and worst > 1e-9),
    }


# --- the env's hover model ----------------------------------------------------------------


def model_toml_from_json(model: Mapping[str, Any]) -> str:
    """The model section of a (normalised) JSON ``EnvConfig`` as the normalised TOML
    ``ModelConfig`` of a ``Simulator`` built from it (the Simulator takes the env's JSON
    form itself; the core validates and normalises)."""
    return _core.Simulator(json.dumps(model, allow_nan=False)).config()


def env_hover(env_config: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The env's trimmed hover: ``config`` (trimmed model TOML), ``initial_state`` (SI),
    ``frequency_hz``, ``steps_per_wingbeat``, ``env_config`` (normalised dict) and the
    core trim's full answer ``trim``.

    Same solver, options and memo as the env (rust/env/hover.rs ``HoverReference``), so
    ``initial_state`` is the env's reset state. Raises ``ValueError`` for an env config with
    ``hover.trim = false`` (no periodic orbit to linearise about) and
    :class:`hawkmoth_gym.NotConvergedError` if the trim fails.
    """
    from ..config import build_config

    cfg = json.loads(build_config(dict(env_config) if env_config else None))
    if not cfg["hover"]["trim"]:
        raise ValueError(
            "the cycle-averaged model linearises about the env's trimmed hover orbit; "
            "this env config has hover.trim = false"
        )
    toml = model_toml_from_json(cfg["model"])
    steps = int(cfg["model"]["integration"]["steps_per_wingbeat"])
    r = _core.trim(toml, variables=list(cfg["hover"]["variables"]), steps_per_wingbeat=steps)
    if not r["converged"]:
        raise _core.NotConvergedError(
            f"hover trim of the env's model did not converge (residual {r['residual']:.3e})"
        )
    return {
        "config": r["config"],
        "initial_state": np.asarray(r["initial_state"], dtype=np.float64),
        "frequency_hz": float(r["frequency_hz"]),
        "steps_per_wingbeat": steps,
        "env_config": cfg,
        "trim": r,
    }


def _action_config(action_set: str, ranges: Mapping[str, float]) -> str:
    """A JSON ``EnvConfig`` holding just the action set and its ranges (the rest default):
    what the core's action mapping reads."""
    names.action_names(action_set)  # a ValueError naming the sets for an unknown one
    return json.dumps({"action_set": action_set, "action_ranges": dict(ranges)})


def action_to_kinematics(
    action: Sequence[float] | npt.NDArray[np.float64],
    action_set: str,
    ranges: Mapping[str, float],
    frequency_hz: float,
) -> tuple[float, dict[str, float], dict[str, float]]:
    """``(frequency_hz, right, left)`` wing modifiers of a normalised action, from the
    core's action mapping (``_core.action_to_kinematics``, the function the env's control
    step applies: each entry clipped to [−1, 1]; about the nominal, unmodified trimmed
    kinematics at ``frequency_hz``)."""
    f, right, left, _ = _core.action_to_kinematics(
        _action_config(action_set, ranges), [float(x) for x in action], float(frequency_hz)
    )
    return f, right, left


def action_to_abdomen(
    action: Sequence[float] | npt.NDArray[np.float64],
    action_set: str,
    ranges: Mapping[str, float],
) -> tuple[float, float]:
    """``(pitch_rad, yaw_rad)`` of the abdomen relative to the thorax for a normalised
    action, from the core's action mapping (the ``abdomen`` set's last two entries, clipped
    to [−1, 1], times ``abdomen_pitch_deg`` / ``abdomen_yaw_deg``); ``(0, 0)`` for the
    other sets."""
    # the frequency does not enter the abdomen's attitude
    _, _, _, abdomen = _core.action_to_kinematics(
        _action_config(action_set, ranges), [float(x) for x in action], 1.0
    )
    return (0.0, 0.0) if abdomen is None else (float(abdomen[0]), float(abdomen[1]))


# --- the model ----------------------------------------------------------------------------


@dataclass
class LinearModel:
    """``ẋ = A x + B a``: x the deviation from hover (:data:`STATE_NAMES`, table N units),
    a the env's normalised actions, time in wingbeats (T = ``units["time_s"]``)."""

    state_names: list[str]
    action_names: list[str]
    A: np.ndarray
    B: np.ndarray
    frequency_hz: float = 0.0
    steps_per_wingbeat: int = 0
    units: dict[str, float] = field(default_factory=dict)
    action_set: str = "default"
    hover_state: np.ndarray | None = field(default=None, repr=False)
    info: dict[str, Any] = field(default_factory=dict, repr=False)

    def discretize(self, dt_wingbeats: float) -> tuple[np.ndarray, np.ndarray]:
        """Exact zero-order hold over ``dt_wingbeats``: ``(Ad, Bd)``."""
        return discretize_zoh(self.A, self.B, float(dt_wingbeats))

    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of A, per wingbeat (sorted by decreasing real part)."""
        lam = np.linalg.eigvals(self.A)
        return lam[np.lexsort((-np.abs(lam.imag), -lam.real))]

    def index(self, name: str) -> int:
        """Position of a state in :attr:`state_names`."""
        return self.state_names.index(name)

    def submodel(self, states: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B)`` restricted to ``states`` (rows and columns of A, rows of B)."""
        idx = [self.index(s) for s in states]
        return self.A[np.ix_(idx, idx)], self.B[idx]

    def controllability(self, dt_wingbeats: float | None = None) -> dict[str, Any]:
        """:func:`controllability` of ``(A, B)``, or of the ZOH ``(Ad, Bd)`` over
        ``dt_wingbeats`` if given."""
        if dt_wingbeats is None:
            return controllability(self.A, self.B)
        return controllability(*self.discretize(dt_wingbeats))

    def modes(self, states: Sequence[str] | None = None) -> list[dict[str, Any]]:
        """Eigenvalues of A (or of the block of ``states``) as modes: one entry per real
        eigenvalue or conjugate pair, ``eigenvalue_per_wingbeat`` {re, im}, the
        equivalent one-wingbeat multiplier ``exp(λ)``, ``frequency_hz``, ``stable``,
        ``t_half`` / ``t_double`` in wingbeats (``None`` for a neutral one)."""
        A = self.A if states is None else self.submodel(states)[0]
        return eigen_modes(np.linalg.eigvals(A), self.frequency_hz)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary: names, matrices, eigenvalues, controllability."""
        ctrl = self.controllability()
        ctrl_d = self.controllability(0.5)
        return {
            "state_names": list(self.state_names),
            "state_units": [STATE_UNITS[s] for s in self.state_names],
            "action_names": list(self.action_names),
            "action_set": self.action_set,
            "time_unit": "wingbeat",
            "frequency_hz": self.frequency_hz,
            "steps_per_wingbeat": self.steps_per_wingbeat,
            "A": np.asarray(self.A).tolist(),
            "B": np.asarray(self.B).tolist(),
            "eigenvalues_per_wingbeat": [
                {"re": float(z.real), "im": float(z.imag)} for z in self.eigenvalues()
            ],
            "modes": self.modes(),
            "controllable": ctrl["controllable"],
            "controllability": {k: v for k, v in ctrl.items() if k != "pbh_per_eigenvalue"},
            "controllable_zoh_half_wingbeat": ctrl_d["controllable"],
            "controllability_zoh_half_wingbeat": {
                k: v for k, v in ctrl_d.items() if k != "pbh_per_eigenvalue"
            },
            **{k: v for k, v in self.info.items() if not k.startswith("_")},
        }


def eigen_modes(eigenvalues: npt.ArrayLike, frequency_hz: float) -> list[dict[str, Any]]:
    """Continuous-time eigenvalues λ per wingbeat → modes (see :meth:`LinearModel.modes`),
    largest real part first; conjugate pairs reported once (positive frequency)."""
    lam = np.asarray(eigenvalues, dtype=complex)
    lam = lam[np.lexsort((-np.abs(lam.imag), -lam.real))]
    used = np.zeros(lam.size, dtype=bool)
    out = []
    for i, z in enumerate(lam):
        if used[i]:
            continue
        used[i] = True
        if abs(z.imag) > 1e-12 * max(1.0, abs(z)):
            j = next(
                (
                    k
                    for k in range(lam.size)
                    if not used[k] and abs(lam[k] - np.conj(z)) < 1e-8 * max(1.0, abs(z))
                ),
                None,
            )
            if j is not None:
                used[j] = True
            z = complex(z.real, abs(z.imag))
        re = float(z.real)
        neutral = abs(re) < 1e-12
        out.append(
            {
                "eigenvalue_per_wingbeat": {"re": re, "im": float(z.imag)},
                "multiplier_equivalent": {
                    "re": float(np.exp(z).real),
                    "im": float(np.exp(z).imag),
                    "abs": float(math.exp(re)),
                },
                "frequency_hz": float(abs(z.imag) / (2.0 * math.pi) * frequency_hz),
                "stable": bool(re < 0.0),
                "t_half": None if neutral or re > 0 else math.log(2.0) / -re,
                "t_double": None if neutral or re < 0 else math.log(2.0) / re,
            }
        )
    return out


def _target(kinematics: tuple[float, dict, dict]) -> tuple[float, dict, dict]:
    f, right, left = kinematics
    return float(f), dict(right), dict(left)


def orbit_jacobians(
    sim: _core.Simulator,
    steps: int,
    actions: Sequence[Callable[[float], tuple[float, dict, dict]]] = (),
    nominal: tuple[float, dict, dict] | None = None,
    state_epsilon: float = STATE_EPSILON,
    action_epsilon: float = ACTION_EPSILON,
    threads: int | None = None,
    abdomen: Sequence[Callable[[float], tuple[float, float]]] = (),
    *,
    env_config: Mapping[str, Any] | None = None,
    frequency_hz: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Instantaneous Jacobians along the orbit the simulator ``sim`` sits on, over one
    wingbeat of ``steps`` RK4 steps from its current instant (``sim`` itself is left as it
    is). Computed in the core (``_core.orbit_jacobians``, on ``threads`` threads; default
    the CPUs available).

    The action columns are either the env's: ``env_config`` (a nested ``EnvConfig``), whose
    ``action_set`` and ``action_ranges`` the core maps as the env does, about the
    unmodified kinematics at ``frequency_hz`` (default: the simulator model's); or given:
    ``actions[i](a)`` the ``(frequency_hz, right, left)`` kinematics of action ``i`` at
    value ``a`` (others zero), ``nominal`` the zero action's, ``abdomen[i](a)`` (one per
    action, or none) the ``(pitch_rad, yaw_rad)`` of the abdomen held at ``a``. Returns
    ``(J, JB, mean)``: ``J[k]`` = ∂f/∂x (12×12) and ``JB[k]`` = ∂f/∂a (12×m) at the k-th
    RK4 sample instant, per wingbeat in nondimensional units (:data:`STATE_NAMES`), and
    ``mean`` the orbit's mean 12-state derivative over the samples (≈ 0 on a periodic
    orbit: a check).
    """
    if env_config is not None:
        return _core.orbit_jacobians(
            sim,
            state_epsilon,
            action_epsilon,
            steps=int(steps),
            threads=threads,
            config=json.dumps(dict(env_config)),
            frequency_hz=None if frequency_hz is None else float(frequency_hz),
        )
    abd = [(ab(action_epsilon), ab(-action_epsilon)) for ab in abdomen]
    targets = [(_target(kin(action_epsilon)), _target(kin(-action_epsilon))) for kin in actions]
    if targets and nominal is None:
        raise ValueError("nominal (the zero action's kinematics) is required with actions")
    return _core.orbit_jacobians(
        sim,
        state_epsilon,
        action_epsilon,
        targets,
        None if nominal is None else _target(nominal),
        steps=int(steps),
        threads=threads,
        abdomen=abd,
    )


def averaged_jacobians(
    sim: _core.Simulator,
    steps: int,
    actions: Sequence[Callable[[float], tuple[float, dict, dict]]] = (),
    nominal: tuple[float, dict, dict] | None = None,
    state_epsilon: float = STATE_EPSILON,
    action_epsilon: float = ACTION_EPSILON,
    threads: int | None = None,
    abdomen: Sequence[Callable[[float], tuple[float, float]]] = (),
    *,
    env_config: Mapping[str, Any] | None = None,
    frequency_hz: float | None = None,
) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Wingbeat means of :func:`orbit_jacobians`: ``(A, B, info)``, per wingbeat,
    nondimensional; ``info["mean_derivative"]`` the plain mean of the samples' derivatives
    (a check: ≈ 0 for the periodic orbit on the uniform grid; unweighted, so not ≈ 0, on the
    reversal grid).
    On the reversal step grid (``integration.grid = "reversal"``, the environments'
    default) the samples are weighted by the grid's spectral quadrature (each sample's
    share of the wingbeat, as the core's trim weights them); the uniform grid keeps the
    plain mean."""
    weights = _step_weights(sim, steps)
    J, JB, mean = orbit_jacobians(
        sim,
        steps,
        actions,
        nominal,
        state_epsilon,
        action_epsilon,
        threads,
        abdomen,
        env_config=env_config,
        frequency_hz=frequency_hz,
    )
    if weights is None:
        return J.mean(axis=0), JB.mean(axis=0), {"mean_derivative": mean.tolist()}
    return (
        np.tensordot(weights, J, axes=1),
        np.tensordot(weights, JB, axes=1),
        {"mean_derivative": mean.tolist()},
    )


def _step_weights(sim: _core.Simulator, steps: int) -> np.ndarray | None:
    """Each RK4 sample's share of the wingbeat on the simulator's step grid (None on the
    uniform grid: equal shares). The grid depends on the time and the kinematics, so the
    shares are those of a fresh simulator of the same configuration at t = 0."""
    doc = json.loads(sim.config_json())
    if doc.get("integration", {}).get("grid", "uniform") == "uniform":
        return None
    if sim.time != 0.0:
        raise ValueError("step weights on the reversal grid need the orbit to start at t = 0")
    times = _core.Simulator(sim.config_json()).trajectory(int(steps), record=["time"])["time"]
    # the grid's spectral quadrature (as the core's trim weights its samples): the time is
    # a linear function plus a periodic one of the sample index, whose derivative at each
    # sample is that sample's share (the trapezoid rule over unequal steps is second order)
    n = int(steps)
    period = times[n] - times[0]
    periodic = times[:n] - times[0] - period * np.arange(n) / n
    omega = 2.0 * np.pi * np.fft.fftfreq(n)
    if n % 2 == 0:
        omega[n // 2] = 0.0  # the Nyquist term has no derivative
    w = period / n + np.real(np.fft.ifft(1j * omega * np.fft.fft(periodic)))
    return w / w.sum()


def jacobian_product(J: np.ndarray) -> np.ndarray:
    """The one-wingbeat transition matrix of ``ẋ = J(t) x`` with ``J`` held piecewise
    constant over each of its ``len(J)`` samples: ``Π_k expm(J[k] / len(J))`` (latest on
    the left). A cross-check of the monodromy matrix from the same Jacobians whose mean is
    the cycle-averaged A."""
    n = len(J)
    M = np.eye(J.shape[1])
    for Jk in J:
        M = scipy.linalg.expm(Jk / n) @ M
    return M


def cycle_averaged_model(
    env_config: Mapping[str, Any] | None = None,
    action_set: str | None = None,
    *,
    state_epsilon: float = STATE_EPSILON,
    action_epsilon: float = ACTION_EPSILON,
    threads: int | None = None,
) -> LinearModel:
    """The cycle-averaged linear model of the env's hover (see the module docstring).

    Args:
        env_config: an ``EnvConfig`` as a nested dict (default: the env's default);
            its ``model``, ``hover`` and ``action_ranges`` are used.
        action_set: ``"default"`` (7 actions), ``"symmetric"`` (4), ``"extended"`` (9) or
            ``"abdomen"`` (9: the default set plus the abdomen's pitch and yaw, held
            deflections); default: the config's ``action_set``.
        state_epsilon, action_epsilon: central-difference steps (nondimensional states,
            normalised actions).
        threads: pool size of the core's Jacobian kernel (default: the CPUs available).

    Returns:
        The :class:`LinearModel` (A per wingbeat, B per unit normalised action).
    """
    hover = env_hover(env_config)
    cfg = hover["env_config"]
    aset = str(action_set or cfg["action_set"])
    action_names = names.action_names(aset)
    ranges = dict(cfg["action_ranges"])
    f0 = hover["frequency_hz"]
    sim = _core.Simulator(hover["config"])
    sim.state = hover["initial_state"]
    units = sim.units()
    A, B, info = averaged_jacobians(
        sim,
        hover["steps_per_wingbeat"],
        state_epsilon=state_epsilon,
        action_epsilon=action_epsilon,
        threads=threads,
        env_config={**cfg, "action_set": aset},
        frequency_hz=f0,
    )
    info.update(
        {
            "method": (
                "wingbeat mean of the instantaneous Jacobian of the fully coupled state "
                "derivative along the env's trimmed hover orbit (central differences at "
                "every RK4 sample instant, state displacement frozen)"
            ),
            "state_epsilon": state_epsilon,
            "action_epsilon": action_epsilon,
            "orbit": f"env trim, {hover['steps_per_wingbeat']} RK4 steps/wingbeat",
            "trim": {k: float(v) for k, v in hover["trim"]["values"].items()},
            "action_ranges": ranges,
        }
    )
    return LinearModel(
        state_names=list(STATE_NAMES),
        action_names=list(action_names),
        A=A,
        B=B,
        frequency_hz=f0,
        steps_per_wingbeat=hover["steps_per_wingbeat"],
        units={k: float(v) for k, v in units.items()},
        action_set=aset,
        hover_state=hover["initial_state"],
        info=info,
    )


__all__ = [
    "ACTION_NAMES",
    "LATERAL",
    "LONGITUDINAL",
    "STATE_NAMES",
    "STATE_UNITS",
    "LinearModel",
    "action_to_abdomen",
    "action_to_kinematics",
    "averaged_jacobians",
    "controllability",
    "cycle_averaged_model",
    "discretize_zoh",
    "eigen_modes",
    "env_hover",
    "jacobian_product",
    "model_toml_from_json",
    "orbit_jacobians",
]
