"""The sensitivity kernels of the core (rust/analysis/sensitivity.rs) against the Python
computation they replaced, kept here as the reference (the code of
hawkmoth_gym/analyses/linear.py and floquet.py before the move, and the numpy-only matrix
exponential and Riccati solver before scipy).

Same finite-difference schemes and steps, so the matrices agree to rounding: the
monodromy matrices and the orbit Jacobians to 1e-9 of their largest entry (the rounding of
the FD differences, ~1e-16/ε), the Floquet multipliers and the averaged model's eigenvalues
to 1e-10. The LQR gain from ``scipy.linalg.solve_discrete_are`` equals the doubling
algorithm's to 1e-9 relative (both solve the same well-conditioned equation to ~1e-13;
the margin covers the conditioning of K = (R + BᵀXB)⁻¹ BᵀXA). ``benches/sensitivity.py``
times both sides with the reference code of this file.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np
import pytest
import scipy.linalg

from hawkmoth_gym import _core
from hawkmoth_gym.analyses import floquet as F
from hawkmoth_gym.analyses import linear as L
from hawkmoth_gym.analyses.trim import HoverReference, hover_reference

# --- the reference: the Python computation before the move -------------------------------

_VEL = slice(7, 10)
_OMEGA = slice(10, 13)
_QUAT = slice(3, 7)
_POS = slice(0, 3)


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` of quaternions ``[w, x, y, z]`` (last axis)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=-1,
    )


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugate (inverse of a unit quaternion)."""
    q = np.asarray(q, dtype=np.float64)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_from_rotation_vector(v: np.ndarray) -> np.ndarray:
    """Unit quaternion of the rotation vector ``v`` (rad): ``exp(v/2)``."""
    v = np.asarray(v, dtype=np.float64)
    a = float(np.linalg.norm(v))
    if a < 1e-300:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.r_[math.cos(0.5 * a), math.sin(0.5 * a) * v / a]


def rotation_vector_from_quat(q: np.ndarray) -> np.ndarray:
    """Rotation vector (rad, angle ≤ π) of the unit quaternion ``q``: ``2 log q``."""
    q = np.asarray(q, dtype=np.float64)
    if q[0] < 0.0:
        q = -q
    s = float(np.linalg.norm(q[1:]))
    if s < 1e-300:
        return np.zeros(3)
    return 2.0 * math.atan2(s, q[0]) * q[1:] / s


def euler321_from_quat(q: np.ndarray) -> np.ndarray:
    """3-2-1 Euler angles ``[roll, pitch, yaw]`` (rad) of body→inertial unit quaternions
    ``[w, x, y, z]`` (last axis; any leading shape)."""
    w, x, y, z = np.moveaxis(np.asarray(q, dtype=np.float64), -1, 0)
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def quat_from_euler321(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Body→inertial unit quaternion of 3-2-1 Euler angles (rad)."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def euler321_rates(roll: float, pitch: float, omega: np.ndarray) -> np.ndarray:
    """``(φ̇, θ̇, ψ̇)`` of the body angular velocity ``omega = (p, q, r)`` (body axes)."""
    p, q, r = omega
    sr, cr = math.sin(roll), math.cos(roll)
    tp, cp = math.tan(pitch), math.cos(pitch)
    return np.array(
        [p + (q * sr + r * cr) * tp, q * cr - r * sr, (q * sr + r * cr) / cp],
    )


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Body → inertial rotation of ``v`` by unit quaternions ``q`` (last axes)."""
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    w = q[..., :1]
    r = q[..., 1:4]
    return v + 2.0 * np.cross(r, np.cross(r, v) + w * v)


# --- matrix exponential and discretisation ------------------------------------------------

_PADE6 = (
    1.0,
    1.0 / 2.0,
    5.0 / 44.0,
    1.0 / 66.0,
    1.0 / 792.0,
    1.0 / 15840.0,
    1.0 / 665280.0,
)


def ref_expm(M: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring with the [6/6] Padé approximant.

    The matrix is scaled by 2^-s so that its 1-norm is ≤ 1/2, where the [6/6] Padé
    truncation error is below 1e-16 relative; then squared s times.
    """
    A = np.asarray(M, dtype=np.float64)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"expm needs a square matrix, got shape {A.shape}")
    norm = float(np.max(np.sum(np.abs(A), axis=0))) if A.size else 0.0
    s = max(0, math.ceil(math.log2(norm / 0.5))) if norm > 0.5 else 0
    X = A / (2.0**s)
    n = A.shape[0]
    eye = np.eye(n)
    powers = [eye, X]
    for _ in range(5):
        powers.append(powers[-1] @ X)
    even = sum(c * P for c, P in zip(_PADE6[0::2], powers[0::2], strict=True))
    odd = sum(c * P for c, P in zip(_PADE6[1::2], powers[1::2], strict=True))
    E = np.linalg.solve(even - odd, even + odd)
    for _ in range(s):
        E = E @ E
    return E


class _StateMap:
    """Nondimensional 12-state displacements of an SI 13-state, and the nondimensional
    12-state derivative of an SI 13-state derivative."""

    def __init__(self, units: Mapping[str, float]) -> None:
        self.v = units["velocity_mps"]
        self.w = units["angular_velocity_radps"]
        self.l = units["length_m"]
        self.t = units["time_s"]

    def displace(self, x: np.ndarray, j: int, eps: float) -> np.ndarray:
        y = x.copy()
        if j < 3:
            y[7 + j] += eps * self.v
        elif j < 6:
            y[10 + j - 3] += eps * self.w
        elif j < 9:
            e = euler321_from_quat(x[_QUAT])
            e[j - 6] += eps
            y[_QUAT] = quat_from_euler321(*e)
        else:
            y[j - 9] += eps * self.l
        return y

    def derivative(self, x: np.ndarray, dx: np.ndarray) -> np.ndarray:
        """12-state derivative per wingbeat, nondimensional."""
        out = np.empty(12)
        out[0:3] = dx[_VEL] / self.v
        out[3:6] = dx[_OMEGA] / self.w
        roll, pitch, _ = euler321_from_quat(x[_QUAT])
        out[6:9] = euler321_rates(roll, pitch, x[_OMEGA])
        out[9:12] = dx[_POS] / self.l
        return out * self.t


def ref_orbit_jacobians(
    sim: _core.Simulator,
    steps: int,
    units: Mapping[str, float],
    actions: Sequence[Callable[[float], tuple[float, dict, dict]]] = (),
    nominal: tuple[float, dict, dict] | None = None,
    state_epsilon: float = L.STATE_EPSILON,
    action_epsilon: float = L.ACTION_EPSILON,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Instantaneous Jacobians along the orbit the simulator ``sim`` sits on (at the
    orbit's start; it is stepped through one wingbeat of ``steps`` RK4 steps).

    ``actions[i](a)`` gives the ``(frequency_hz, right, left)`` kinematics of action ``i``
    at value ``a`` (others zero); ``nominal`` is the zero action's. Returns ``(J, JB,
    mean)``: ``J[k]`` = ∂f/∂x (12×12) and ``JB[k]`` = ∂f/∂a (12×m) at the k-th RK4 sample
    instant, per wingbeat in nondimensional units (:data:`STATE_NAMES`), and ``mean`` the
    orbit's mean 12-state derivative over the samples (≈ 0 on a periodic orbit: a check).
    """
    smap = _StateMap(units)
    n, m = 12, len(actions)
    J = np.zeros((steps, n, n))
    JB = np.zeros((steps, n, m))
    mean = np.zeros(n)
    for k in range(steps):
        x = sim.state
        mean += smap.derivative(x, sim.diagnostics()["state_derivative"])
        for j in range(n):
            col = np.zeros(n)
            for sign in (1.0, -1.0):
                y = smap.displace(x, j, sign * state_epsilon)
                sim.state = y
                col += sign * smap.derivative(y, sim.diagnostics()["state_derivative"])
            J[k, :, j] = col / (2.0 * state_epsilon)
        sim.state = x
        if m:
            assert nominal is not None
            for i, kin in enumerate(actions):
                col = np.zeros(n)
                for sign in (1.0, -1.0):
                    f, right, left = kin(sign * action_epsilon)
                    sim.blend_kinematics(f, right=right, left=left, duration_s=0.0)
                    col += sign * smap.derivative(x, sim.diagnostics()["state_derivative"])
                JB[k, :, i] = col / (2.0 * action_epsilon)
            f0, r0, l0 = nominal
            sim.blend_kinematics(f0, right=r0, left=l0, duration_s=0.0)
        sim.step(1)
    return J, JB, mean / steps


class RefSection:
    """The old OrbitSection: pack, one wingbeat, unpack, all in Python."""

    def __init__(self, ref: HoverReference) -> None:
        self.ref = ref
        self.units = ref.units
        self.steps = ref.steps_per_wingbeat
        self.x0 = np.asarray(ref.initial_state, dtype=np.float64)
        sim = ref.simulator()
        sim.step(self.steps)
        self.xT = sim.state

    def _scale(self, name: str) -> float:
        if name in ("u", "v", "w"):
            return self.units["velocity_mps"]
        if name in ("p", "q", "r"):
            return self.units["angular_velocity_radps"]
        if name in ("X", "Y", "Z"):
            return self.units["length_m"]
        return 1.0

    def pack(self, z: np.ndarray, states: Sequence[str]) -> np.ndarray:
        """The SI state at the orbit's start displaced by ``z``."""
        x = self.x0.copy()
        rv = np.zeros(3)
        for name, value in zip(states, z, strict=True):
            k = L.STATE_NAMES.index(name)
            if k < 3:
                x[7 + k] += value * self._scale(name)
            elif k < 6:
                x[10 + k - 3] += value * self._scale(name)
            elif k < 9:
                rv[k - 6] += value
            else:
                x[k - 9] += value * self._scale(name)
        x[3:7] = quat_multiply(self.x0[3:7], quat_from_rotation_vector(rv))
        return x

    def unpack(self, x: np.ndarray, states: Sequence[str]) -> np.ndarray:
        """The deviation of the SI state ``x`` from the orbit one wingbeat on."""
        rv = rotation_vector_from_quat(quat_multiply(quat_conjugate(self.xT[3:7]), x[3:7]))
        out = np.empty(len(states))
        for i, name in enumerate(states):
            k = L.STATE_NAMES.index(name)
            if k < 3:
                out[i] = (x[7 + k] - self.xT[7 + k]) / self._scale(name)
            elif k < 6:
                out[i] = (x[10 + k - 3] - self.xT[10 + k - 3]) / self._scale(name)
            elif k < 9:
                out[i] = rv[k - 6]
            else:
                out[i] = (x[k - 9] - self.xT[k - 9]) / self._scale(name)
        return out

    def flow(self, z: np.ndarray, states: Sequence[str]) -> np.ndarray:
        """One wingbeat of the fully coupled model from the displaced start."""
        sim = self.ref.simulator()
        sim.state = self.pack(z, states)
        sim.step(self.steps)
        return self.unpack(sim.state, states)

    def monodromy(self, states: Sequence[str], eps: float) -> np.ndarray:
        """:func:`monodromy_fd` of the one-wingbeat map over ``states``."""
        return F.monodromy_fd(lambda z: self.flow(z, states), len(states), eps)


def ref_solve_dare(
    A: np.ndarray,
    B: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray,
    *,
    tol: float = 1e-12,
    max_iter: int = 200,
    residual_tol: float = 1e-7,
) -> np.ndarray:
    """The stabilising solution X of the discrete algebraic Riccati equation

    ``X = Aᵀ X A − Aᵀ X B (R + Bᵀ X B)⁻¹ Bᵀ X A + Q``

    by the structure-preserving doubling algorithm (numpy only): with ``G = B R⁻¹ Bᵀ``,
    ``A₀ = A, G₀ = G, H₀ = Q`` and ``W = I + G_k H_k``,
    ``A_{k+1} = A_k W⁻¹ A_k``, ``G_{k+1} = G_k + A_k W⁻¹ G_k A_kᵀ``,
    ``H_{k+1} = H_k + A_kᵀ H_k W⁻¹ A_k``; H_k converges quadratically to X when (A, B) is
    stabilisable and (A, Q^½) detectable.

    Checks convergence, the Riccati residual (relative, ``residual_tol``) and that the
    closed loop ``A − B K`` is stable (spectral radius < 1); raises RuntimeError
    otherwise. Float arrays of consistent shapes.
    """
    # (the input checks of the original are left out: the callers here pass valid input)
    n = A.shape[0]
    Q = 0.5 * (Q + Q.T)
    R = 0.5 * (R + R.T)
    eye = np.eye(n)
    Ak = A.copy()
    Gk = B @ np.linalg.solve(R, B.T)
    Gk = 0.5 * (Gk + Gk.T)
    Hk = Q.copy()
    converged = False
    for _ in range(max_iter):
        W = eye + Gk @ Hk
        try:
            WA = np.linalg.solve(W, Ak)
            WG = np.linalg.solve(W, Gk)
        except np.linalg.LinAlgError as err:
            raise RuntimeError("singular doubling step (I + G H)") from err
        H_next = Hk + Ak.T @ Hk @ WA
        G_next = Gk + Ak @ WG @ Ak.T
        A_next = Ak @ WA
        H_next = 0.5 * (H_next + H_next.T)
        G_next = 0.5 * (G_next + G_next.T)
        if not (np.all(np.isfinite(H_next)) and np.all(np.isfinite(A_next))):
            raise RuntimeError("the doubling iteration overflowed (not stabilisable/detectable?)")
        change = np.linalg.norm(H_next - Hk, 1)
        Ak, Gk, Hk = A_next, G_next, H_next
        if change <= tol * max(1.0, np.linalg.norm(Hk, 1)):
            converged = True
            break
    if not converged:
        raise RuntimeError(
            f"no convergence in {max_iter} doubling steps (is (A, B) stabilisable and "
            "(A, Q^1/2) detectable? a neutral, uncontrollable state with a weight in Q "
            "has no stabilising solution)"
        )
    X = Hk
    S = R + B.T @ X @ B
    K = np.linalg.solve(S, B.T @ X @ A)
    resid = A.T @ X @ A - A.T @ X @ B @ K + Q - X
    scale = max(1.0, np.linalg.norm(X, 1))
    if np.linalg.norm(resid, 1) > residual_tol * scale:
        raise RuntimeError(f"residual {np.linalg.norm(resid, 1) / scale:.2e} too large")
    rho = float(np.max(np.abs(np.linalg.eigvals(A - B @ K)))) if n else 0.0
    if not rho < 1.0:
        raise RuntimeError(f"the solution is not stabilising (spectral radius {rho:.6f})")
    return X


def ref_averaged_model(action_set: str = "default") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The old cycle_averaged_model's (A, B, mean derivative), all in Python."""
    hover = L.env_hover(None)
    cfg = hover["env_config"]
    ranges = dict(cfg["action_ranges"])
    f0 = hover["frequency_hz"]
    m = len(L.ACTION_NAMES[action_set])

    def kin(i: int) -> Callable[[float], tuple[float, dict, dict]]:
        def at(a: float) -> tuple[float, dict, dict]:
            action = np.zeros(m)
            action[i] = a
            return L.action_to_kinematics(action, action_set, ranges, f0)

        return at

    sim = _core.Simulator(hover["config"])
    sim.state = hover["initial_state"]
    # the samples' shares of the wingbeat on the env's step grid (equal on the uniform grid;
    # the reversal grid's spectral quadrature, the model's own weighting)
    w = L._step_weights(sim, hover["steps_per_wingbeat"])
    J, JB, mean = ref_orbit_jacobians(
        sim,
        hover["steps_per_wingbeat"],
        sim.units(),
        [kin(i) for i in range(m)],
        L.action_to_kinematics(np.zeros(m), action_set, ranges, f0),
    )
    if w is None:
        return J.mean(axis=0), JB.mean(axis=0), mean
    return np.tensordot(w, J, axes=1), np.tensordot(w, JB, axes=1), mean


def ref_zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * dt
    M[:n, n:] = B * dt
    E = ref_expm(M)
    return E[:n, :n], E[:n, n:]


# --- the comparisons ----------------------------------------------------------------------


def _close(new: np.ndarray, old: np.ndarray, rel: float = 1e-9) -> None:
    scale = max(1.0, float(np.max(np.abs(old))))
    np.testing.assert_allclose(new, old, rtol=0, atol=rel * scale)


def _multipliers_close(new: np.ndarray, old: np.ndarray, tol: float = 1e-10) -> None:
    a = F.sort_multipliers(np.linalg.eigvals(new))
    b = F.sort_multipliers(np.linalg.eigvals(old))
    assert np.max(np.abs(a - b)) < tol, (a, b)


@pytest.fixture(scope="module")
def ref() -> HoverReference:
    return hover_reference()


@pytest.mark.parametrize("eps", F.EPSILONS)
def test_reduced_monodromy_matches_the_python_reference(ref: HoverReference, eps: float) -> None:
    old = RefSection(ref).monodromy(F.REDUCED_STATES, eps)
    new = F.OrbitSection(ref).monodromy(F.REDUCED_STATES, eps)
    # the FD differences round at ~1e-16/ε of the state: 1e-9 of the entries at ε = 1e-7
    _close(new, old, rel=1e-9)
    if 1e-6 <= eps <= 1e-3:
        _multipliers_close(new, old)


def test_full_monodromy_and_study_match_the_python_reference(ref: HoverReference) -> None:
    old = RefSection(ref).monodromy(F.FULL_STATES, 1e-5)
    new = F.OrbitSection(ref).monodromy(F.FULL_STATES, 1e-5)
    _close(new, old, rel=1e-10)
    _multipliers_close(new, old)
    # one parallel run of every step equals the steps one at a time
    section = F.OrbitSection(ref, threads=2)
    many = section.monodromies(F.REDUCED_STATES, F.EPSILONS)
    for eps, M in zip(F.EPSILONS, many, strict=True):
        np.testing.assert_array_equal(
            M, F.OrbitSection(ref, threads=1).monodromy(F.REDUCED_STATES, eps)
        )
    # the step-size study chooses the step it chose before the move
    study = F.step_size_study(section)
    assert study["chosen_epsilon"] == 1e-6


def test_the_section_reuses_the_study_columns_bit_for_bit(ref: HoverReference) -> None:
    # the 12-state matrix after the study: 8 columns from the study, 4 computed; the same
    # numbers as one direct core call, and the Python path's multipliers
    section = F.OrbitSection(ref, threads=2)
    study = section.monodromies(F.REDUCED_STATES, F.EPSILONS)
    M12 = section.monodromy(F.FULL_STATES, 1e-6)
    sim, steps = ref.simulator(), ref.steps_per_wingbeat
    direct = _core.monodromy(sim, list(F.FULL_STATES), [1e-6], steps=steps, threads=1)
    np.testing.assert_array_equal(M12, direct[0])
    direct8 = _core.monodromy(sim, list(F.REDUCED_STATES), list(F.EPSILONS), steps=steps)
    for M, D in zip(study, direct8, strict=True):
        np.testing.assert_array_equal(M, D)
    old = RefSection(ref).monodromy(F.FULL_STATES, 1e-6)
    _close(M12, old, rel=1e-9)
    _multipliers_close(M12, old)
    # rows apart from the columns: the sub-block of the full matrix
    rows = _core.monodromy(sim, ["w", "q"], [1e-6], steps=steps, rows=["q", "X", "w"])[0]
    i = [F.FULL_STATES.index(s) for s in ("q", "X", "w")]
    j = [F.FULL_STATES.index(s) for s in ("w", "q")]
    np.testing.assert_array_equal(rows, direct[0][np.ix_(i, j)])
    with pytest.raises(_core.ConfigError, match="rows"):
        _core.monodromy(sim, ["w"], [1e-6], steps=steps, rows=["w", "w"])


def test_orbit_jacobians_match_the_python_reference(ref: HoverReference) -> None:
    sim = ref.simulator()
    J0, _, mean0 = ref_orbit_jacobians(ref.simulator(), ref.steps_per_wingbeat, sim.units())
    J, JB, mean = L.orbit_jacobians(sim, ref.steps_per_wingbeat)
    assert J.shape == J0.shape == (ref.steps_per_wingbeat, 12, 12) and JB.shape[2] == 0
    _close(J, J0, rel=1e-9)
    _close(mean, mean0, rel=1e-12)
    # the simulator is left where it was
    np.testing.assert_array_equal(sim.state, ref.simulator().state)
    assert sim.time == 0.0
    # the Floquet cross-check built on them
    idx = [F.FULL_STATES.index(s) for s in F.REDUCED_STATES]
    _multipliers_close(
        L.jacobian_product(J[:, idx][:, :, idx]),
        L.jacobian_product(J0[:, idx][:, :, idx]),
    )


@pytest.mark.parametrize("action_set", ["default", "symmetric"])
def test_averaged_model_matches_the_python_reference(action_set: str) -> None:
    A0, B0, mean0 = ref_averaged_model(action_set)
    model = L.cycle_averaged_model(action_set=action_set)
    _close(model.A, A0, rel=1e-10)
    _close(model.B, B0, rel=1e-10)
    _close(np.asarray(model.info["mean_derivative"]), mean0, rel=1e-12)
    lam = np.sort_complex(np.linalg.eigvals(model.A))
    lam0 = np.sort_complex(np.linalg.eigvals(A0))
    assert np.max(np.abs(lam - lam0)) < 1e-10


def test_results_do_not_depend_on_the_pool(ref: HoverReference) -> None:
    hover = L.env_hover(None)
    sim = _core.Simulator(hover["config"])
    sim.state = hover["initial_state"]
    f0 = hover["frequency_hz"]
    ranges = hover["env_config"]["action_ranges"]

    def kin(a: float) -> tuple[float, dict, dict]:
        return L.action_to_kinematics([a, 0, 0, 0, 0, 0, 0], "default", ranges, f0)

    nominal = kin(0.0)
    one = L.orbit_jacobians(sim, 40, [kin], nominal, threads=1)
    two = L.orbit_jacobians(sim, 40, [kin], nominal, threads=2)
    for a, b in zip(one, two, strict=True):
        np.testing.assert_array_equal(a, b)


def test_lqr_gain_matches_the_doubling_reference() -> None:
    from hawkmoth_gym.controllers import LQRController

    model = L.cycle_averaged_model()
    lqr = LQRController.from_env_config(linear_model=model)
    info = lqr.design_info
    Ad, Bd = ref_zoh(model.A, model.B, info["dt_wingbeats"])
    _close(info["Ad"], Ad, rel=1e-13)
    _close(info["Bd"], Bd, rel=1e-13)
    Q, R = info["Q"], info["R"]
    X = ref_solve_dare(Ad, Bd, Q, R)
    K = np.linalg.solve(R + Bd.T @ X @ Bd, Bd.T @ X @ Ad)
    np.testing.assert_allclose(info["X"], X, rtol=1e-9, atol=1e-12 * np.max(np.abs(X)))
    np.testing.assert_allclose(lqr.K, K, rtol=1e-9, atol=1e-12 * np.max(np.abs(K)))


def test_expm_and_zoh_against_the_pade_reference() -> None:
    rng = np.random.default_rng(3)
    for _ in range(5):
        A = rng.normal(size=(6, 6)) * 2.0
        np.testing.assert_allclose(scipy.linalg.expm(A), ref_expm(A), rtol=1e-11, atol=1e-12)
    A, B = rng.normal(size=(4, 4)), rng.normal(size=(4, 2))
    Ad, Bd = L.discretize_zoh(A, B, 0.5)
    Ad0, Bd0 = ref_zoh(A, B, 0.5)
    np.testing.assert_allclose(Ad, Ad0, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Bd, Bd0, rtol=1e-12, atol=1e-14)


# --- the kernels' inputs ------------------------------------------------------------------


def test_kernel_inputs_are_checked(ref: HoverReference) -> None:
    sim = ref.simulator()
    with pytest.raises(_core.ConfigError, match="states"):
        _core.monodromy(sim, ["u", "heading"], [1e-5])
    with pytest.raises(_core.ConfigError, match="twice"):
        _core.monodromy(sim, ["u", "u"], [1e-5])
    with pytest.raises(_core.ConfigError, match="epsilons"):
        _core.monodromy(sim, ["u"], [0.0])
    with pytest.raises(_core.ConfigError, match="threads"):
        _core.monodromy(sim, ["u"], [1e-5], threads=0)
    with pytest.raises(_core.ConfigError, match="state_epsilon"):
        _core.orbit_jacobians(sim, -1.0, 1e-4)
    target = (ref.frequency_hz, {}, {})
    with pytest.raises(_core.ConfigError, match="nominal"):
        _core.orbit_jacobians(sim, 1e-5, 1e-4, [(target, target)])
    with pytest.raises(_core.InvalidActionError, match=r"right\.bogus"):
        _core.orbit_jacobians(sim, 1e-5, 1e-4, [((1.0, {"bogus": 1.0}, None), target)], target)


# --- one Euler convention: the core's -----------------------------------------------------


def test_core_euler_convention() -> None:
    rng = np.random.default_rng(5)
    angles = rng.uniform([-3, -1.5, -3], [3, 1.5, 3], size=(50, 3))  # yaw, pitch, roll
    q = np.array([_core.quat_from_euler_321(*a) for a in angles])
    # the same quaternion as the reference formula, whose argument order is reversed
    ref_q = np.array([quat_from_euler321(r, p, y) for y, p, r in angles])
    np.testing.assert_allclose(q, ref_q, atol=1e-15)
    back = _core.euler_321_from_quat(q)
    assert back.shape == (50, 3)
    np.testing.assert_allclose(back, angles, atol=1e-12)
    np.testing.assert_allclose(back[:, ::-1], euler321_from_quat(q), atol=1e-12)
    # any leading shape, any strides
    grid = np.stack([q[:10], q[10:20]])
    np.testing.assert_allclose(_core.euler_321_from_quat(grid), back[:20].reshape(2, 10, 3))
    states = np.zeros((50, 13))
    states[:, 3:7] = q
    np.testing.assert_allclose(_core.euler_321_from_quat(states[:, 3:7]), back)
    # rotations: one vector or one per quaternion
    v = rng.normal(size=(50, 3))
    np.testing.assert_allclose(_core.quat_rotate(q, v), quat_rotate(q, v), atol=1e-14)
    np.testing.assert_allclose(
        _core.quat_rotate(q, np.array([0.0, 0.0, 1.0])),
        quat_rotate(q, np.tile([0.0, 0.0, 1.0], (50, 1))),
        atol=1e-14,
    )
    with pytest.raises(_core.InvalidStateError, match="q"):
        _core.euler_321_from_quat(np.zeros((3, 3)))
    with pytest.raises(_core.InvalidStateError, match="v"):
        _core.quat_rotate(q, np.zeros((49, 3)))
    with pytest.raises(_core.InvalidStateError, match="q"):
        _core.euler_321_from_quat([1.0, 0.0, 0.0, 0.0])
    # linear.py no longer carries its own rotation maths
    for name in ("quat_from_euler321", "euler321_from_quat", "quat_rotate", "expm"):
        assert not hasattr(L, name)
