"""Type stub of the compiled extension module ``hawkmoth_gym._core`` (rust/python/).

Hand-written, and checked against the built extension by mypy's stubtest (``make lint``,
tests/typing/check_stub.py): every name the module exports, every method and property of
its classes, and every signature must match. The binding classes are ``@final`` (a
``#[pyclass]`` without ``subclass`` cannot be subclassed) and are built by ``__new__``
(pyo3's ``#[new]``).
"""

from collections.abc import Mapping, Sequence
from typing import Any, final

import numpy as np
import numpy.typing as npt
from typing_extensions import Self

__version__: str
#: Length of the simulator state ``[X, Y, Z, qw, qx, qy, qz, u, v, w, p, q, r]``.
STATE_LEN: int
#: Names of the simulator state's components, in order (rust/state.rs).
STATE_NAMES: tuple[str, ...]
#: Most RK4 steps one ``Simulator.step`` / ``run_for`` call may take (10**10).
MAX_STEPS_PER_CALL: int
#: Why an episode ended, in code order (``none``, ``tilt``, ``position``, ``diverged``,
#: ``time_limit``, ``speed`` (the cruise task's)): ``BatchEnv.step``'s
#: ``info["termination_reason"]`` indexes it.
TERMINATION_REASONS: tuple[str, ...]
#: The configuration limits the core enforces: ``max_flower_samples``,
#: ``max_flower_frequency_hz``, ``max_flower_amplitude_r``, ``max_action_dim``.
LIMITS: dict[str, int | float]
#: Most environments one ``BatchEnv`` holds (2**16; more is a ConfigError naming
#: ``num_envs`` before anything is built).
MAX_NUM_ENVS: int
#: Longest map of ``monodromy`` / sample window of ``orbit_jacobians``, in wingbeats.
KERNEL_MAX_WINGBEATS: int

_F32 = npt.NDArray[np.float32]
_F64 = npt.NDArray[np.float64]
_Bool = npt.NDArray[np.bool_]
# A C-contiguous float32 or float64 numpy array (anything else raises).
_FloatArray = npt.NDArray[np.float32] | npt.NDArray[np.float64]
_Vec3 = tuple[float, float, float] | list[float]

__all__ = [
    "KERNEL_MAX_WINGBEATS",
    "LIMITS",
    "MAX_NUM_ENVS",
    "MAX_STEPS_PER_CALL",
    "STATE_LEN",
    "STATE_NAMES",
    "TERMINATION_REASONS",
    "BatchEnv",
    "ConfigError",
    "EnvClosedError",
    "HawkmothError",
    "InternalError",
    "InvalidActionError",
    "InvalidIndexError",
    "InvalidStateError",
    "NotConvergedError",
    "SimulationDivergedError",
    "Simulator",
    "__version__",
    "_debug_panic",
    "_raise_core_error",
    "action_sets",
    "action_to_kinematics",
    "euler_321_from_quat",
    "monodromy",
    "orbit_jacobians",
    "quat_from_euler_321",
    "quat_rotate",
    "task_spec",
    "trim",
]

class HawkmothError(Exception):
    """Root of every exception raised by hawkmoth_gym."""

class ConfigError(HawkmothError, ValueError):
    """A configuration value or document is invalid; ``field`` names the offending key."""

    field: str | None
    reason: str | None

class InvalidActionError(HawkmothError, ValueError):
    """An action or control input is invalid (non-finite, wrong length, out of range)."""

    field: str | None
    reason: str | None

class InvalidStateError(HawkmothError, ValueError):
    """A state vector given to the simulator is invalid (wrong length, non-finite, ...)."""

    field: str | None
    reason: str | None

class InvalidIndexError(HawkmothError, IndexError):
    """An environment index is out of range (or not a non-negative integer); ``field``
    names the argument."""

    field: str | None
    reason: str | None

class EnvClosedError(HawkmothError, RuntimeError):
    """The environment was closed: ``step``, ``reset`` and the disturbance setters refuse."""

    reason: str | None

class InternalError(HawkmothError, RuntimeError):
    """A bug inside the Rust core (a caught panic; please report it with the message). The
    object it happened in refuses further calls: build a new one."""

    reason: str | None

class SimulationDivergedError(HawkmothError, RuntimeError):
    """The simulation produced a non-finite state and was stopped; ``time_s`` is when, in s."""

    time_s: float | None
    reason: str | None

class NotConvergedError(HawkmothError, RuntimeError):
    """An iterative analysis (trim, Floquet, ...) did not converge; ``analysis`` names it."""

    analysis: str | None
    reason: str | None

def _raise_core_error(variant: str, a: str = ..., b: str = ..., time_s: float = 0.0) -> None:
    """Test hook: raise the exception that the core error ``variant`` maps to."""

def _debug_panic(message: str = ...) -> None:
    """Test hook: panics in Rust with ``message``; raises InternalError (never
    ``PanicException``)."""

def trim(
    config: str | None = None,
    variables: list[str] | None = None,
    free_pitch: bool = False,
    pitch_rad: float = 0.0,
    steps_per_wingbeat: int | None = None,
    tolerance: float = 1e-10,
    max_iterations: int | None = None,
    speed_mps: float = 0.0,
    climb_mps: float = 0.0,
) -> dict[str, Any]:
    """Hover trim of the model TOML ``config`` by shooting over one wingbeat (memoised).

    ``variables`` among ``phi_a0, alpha_a0, theta_a0, frequency_hz, stroke_scale``
    (default ``["phi_a0", "alpha_a0", "frequency_hz"]``). Returns ``config`` (trimmed TOML),
    ``values``, ``initial_values``, ``initial_state`` (13, SI), ``converged``, ``residual``,
    ``iterations``, ``mean_velocity``, ``peak_to_peak`` (nondimensional),
    ``meets_one_percent_rule``, ``lift_to_weight``, ``lift_to_weight_trimmed``,
    ``orbit_lift_to_weight``, ``frequency_hz``, ``steps_per_wingbeat``, ``orbit_times`` (s),
    ``orbit_states`` (n+1 × 13). ``steps_per_wingbeat`` (None: 160) and ``max_iterations``
    (None: 40) outside ``[0, 2**32)`` raise ConfigError naming them. ``speed_mps`` (m/s,
    |V| <= 10, else ConfigError ``trim.speed_mps``) trims level forward flight at V in still
    air (0: hover, unchanged); the dict adds ``speed_mps``, ``mean_earth_velocity_mps``,
    ``mean_lift_coefficient``, ``aerodynamic_power_W``, ``body_angle_deg``,
    ``rms_r2_speed_mps``. ``climb_mps`` (m/s, positive up, |W| <= 5, else ConfigError
    ``trim.climb_mps``; combines with ``speed_mps``) adds a commanded mean climb rate; the
    dict adds ``climb_mps`` and ``flapping_power_W`` (the hinges' mean power, W).
    """

@final
class Simulator:
    """The physics simulator: model + wing kinematics + wind + pulses + state, advanced by
    fixed RK4 steps. Configuration is a ``ModelConfig``: a dict or a JSON object, the form
    ``BatchEnv`` takes for its ``model`` section (a TOML document is still read); SI
    units."""

    # --- the config form (one form for Simulator and BatchEnv) ---------------------------
    def __new__(cls, config: dict[str, Any] | str | None = None) -> Self:
        """A simulator of ``config``: a dict, a JSON object text, or a TOML document text
        (default: the study's hawkmoth).

        Raises ConfigError for an unparsable or invalid document."""

    def config_json(self) -> str:
        """This simulator's configuration as a JSON object (every default filled in)."""

    @staticmethod
    def toml_document(document: str) -> str:
        """A TOML document of the JSON object ``document`` (a partial ``ModelConfig``; not
        validated), written by the core's TOML library."""
    # --- end of the config form block ------------------------------------------------------
    @staticmethod
    def default_config() -> str:
        """The default configuration as TOML."""

    def config(self) -> str:
        """This simulator's configuration as TOML."""

    def units(self) -> dict[str, float]:
        """Nondimensional units: ``velocity_mps``, ``angular_velocity_radps``, ``length_m``,
        ``force_n``, ``moment_nm``, ``time_s``, ``mean_chord_m`` (SI values)."""

    @property
    def time(self) -> float:
        """Time, s."""

    @property
    def dt(self) -> float:
        """RK4 step, s: the step on the uniform grid (``integration.grid = "uniform"``),
        the mean step on the reversal grid (whose half-strokes of ``steps_per_wingbeat / 2``
        steps last exactly that many mean steps)."""

    @property
    def steps_per_wingbeat(self) -> int:
        """RK4 steps per wingbeat."""

    @property
    def state(self) -> _F64:
        """State ``[X, Y, Z, qw, qx, qy, qz, u, v, w, p, q, r]`` (m, body→inertial
        quaternion, m/s, rad/s) as a new float64 array of shape ``(STATE_LEN,)``."""

    @state.setter
    def state(self, value: _FloatArray) -> None:
        """Sets the state (the quaternion is normalised). Raises InvalidStateError for a
        wrong shape, dtype or layout (``field == "state"``), a non-finite component
        (``field`` names it, e.g. ``"v"``), a quaternion that cannot be normalised
        (``field == "quaternion"``), or a speed, angular speed or position beyond the
        bounds a step enforces (``"velocity"``, ``"angular_velocity"``, ``"position"``).
        The state is unchanged on error."""

    def step(self, n: int | None = None) -> None:
        """Advances ``n`` RK4 steps (None: 1; ``0 <= n <= MAX_STEPS_PER_CALL``, else
        ConfigError naming ``n``), the GIL released; Ctrl-C raises KeyboardInterrupt within
        milliseconds, keeping the steps taken. A divergence raises SimulationDivergedError
        and keeps the last finite state."""

    def trajectory(self, n: int, record: list[str] = ...) -> dict[str, Any]:
        """Advances ``n`` RK4 steps (``0 <= n <= 10_000_000``) in one call, the GIL
        released, recording what ``record`` names (default ``["state"]``; any of
        ``"time"`` (s), ``"state"`` (13) and ``"wing_angles"`` (``[right, left]`` × (φ, θ,
        α), rad)) at the start and after every step, as arrays of ``steps + 1`` rows; also
        ``steps`` (taken) and ``diverged_s`` (None, or the time of a divergence, where the
        run stops at the last finite state). Bit for bit what ``step(1)`` in a loop gives.
        ConfigError naming ``n`` or ``record`` for a bad argument."""

    def run_for(self, duration_s: float) -> None:
        """Advances by ``duration_s`` (finite, >= 0, rounded to whole steps, at most
        ``MAX_STEPS_PER_CALL``; else ConfigError naming ``duration_s``); as ``step``."""

    def blend_kinematics(
        self,
        frequency_hz: float,
        right: dict[str, float] | None = None,
        left: dict[str, float] | None = None,
        duration_s: float | None = None,
    ) -> None:
        """Blends to new kinematic parameters over ``duration_s``: ``frequency_hz`` and, per
        wing, ``stroke_offset_rad``, ``stroke_scale``, ``deviation_offset_rad``,
        ``deviation_scale``, ``feathering_offset_rad``, ``feathering_scale``. An unknown key
        or a non-number value raises InvalidActionError (``field`` e.g. ``"right.colour"``);
        a non-number ``frequency_hz`` / ``duration_s`` raises ConfigError naming it."""

    def add_study_disturbance(self, name: str, start_s: float) -> None:
        """Schedules one of the study's six disturbance pulses (``"longitudinal_1"`` …
        ``"lateral_3"``) at ``start_s`` (finite, else ConfigError), one wingbeat long."""

    def add_pulse(
        self,
        start_s: float,
        duration_s: float,
        force_body_n: _Vec3,
        moment_body_nm: _Vec3,
    ) -> None:
        """Schedules a force/moment pulse (body axes, N and N·m; cubic smooth-step shape).
        A wrong type or a non-finite value raises ConfigError (``field`` e.g.
        ``"pulse.force_body_n"``)."""

    def clear_pulses(self) -> None:
        """Removes every scheduled pulse."""

    def set_constraint(self, dof: str | None = None) -> None:
        """Frees one stroke-plane DOF (``"u" "v" "w" "p" "q" "r"``) and holds the other
        five, or returns to free flight with ``None``."""

    def dof_axis(self, dof: str) -> list[float]:
        """Unit axis (body axes) of a stroke-plane DOF."""

    def diagnostics(self) -> dict[str, Any]:
        """Diagnostics at the current instant: ``time_s``; ``{right,left}_angles_rad``,
        ``_rates_radps``, ``_accelerations_radps2`` (φ, θ, α); ``aero_force_body_n``,
        ``aero_moment_body_nm`` (about the body CM), ``external_force_body_n``,
        ``external_moment_body_nm``, ``wind_inertial_mps``; ``linear_momentum``,
        ``angular_momentum`` (inertial axes, about the inertial origin),
        ``kinetic_energy_j``, ``potential_energy_j``, ``system_cm_m``; ``euler_321_rad``
        (yaw, pitch, roll); ``state_derivative`` (float64 array)."""

    @property
    def total_mass_kg(self) -> float:
        """Total mass, kg."""

    def _debug_panic(self) -> None:
        """Test hook: panics inside this object; raises InternalError, and every later
        call on the object raises InternalError too."""

    def __deepcopy__(self, memo: Any) -> Simulator: ...

@final
class BatchEnv:
    """N hover environments stepped in parallel in one call (GIL released), with one of
    Gymnasium's autoreset modes. The engine of ``HawkmothHoverEnv`` (a batch of one,
    ``"off"``), ``HawkmothVectorEnv`` and the SB3 adapter (``"same_step"``)."""

    def __new__(
        cls,
        configs: list[str],
        seeds: list[int],
        threads: int | None = None,
        autoreset: str | bool | None = None,
        max_episode_steps: int | None = None,
    ) -> Self:
        """``configs``: one JSON ``EnvConfig`` per environment; ``seeds``: one integer in
        ``[0, 2**64)`` per environment; ``threads``: pool size (None: 1; >= 1; 1: no pool;
        bounded by the CPUs and the environments); ``autoreset``: ``"next_step"``,
        ``"same_step"`` (default), ``"disabled"`` or ``"off"`` (``True``: same-step,
        ``False``: off); ``max_episode_steps``: truncate each episode after this many
        control steps (as ``TimeLimit``). A bad seed or thread count raises ConfigError
        naming it (``"seeds[2]"``, ``"threads"``). The hover trims run GIL-released."""

    @property
    def autoreset_mode(self) -> str:
        """The autoreset mode's name."""

    @property
    def lane_path(self) -> str:
        """The lane path this batch steps groups of four environments on (``"scalar"``,
        ``"portable"`` or ``"v3"``)."""

    @staticmethod
    def detected_lane_path() -> str:
        """The lane path a new batch uses on this machine unless ``HAWKMOTH_LANES`` says
        otherwise: ``"v3"`` (AVX2 + FMA kernels) where the CPU has them, else ``"scalar"``."""

    @property
    def max_episode_steps(self) -> int | None:
        """The step limit per episode (None: only ``termination.max_wingbeats``)."""

    @property
    def ended(self) -> _Bool:
        """Per environment: its episode ended and it was not reset since."""

    @staticmethod
    def default_config() -> str:
        """The default ``EnvConfig`` as JSON."""

    @staticmethod
    def normalise_config(config: str) -> str:
        """Validates a JSON ``EnvConfig`` and returns it normalised (all defaults filled in).
        Raises ConfigError."""

    @property
    def num_envs(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def action_dim(self) -> int: ...
    @property
    def threads(self) -> int:
        """Size of the thread pool (the requested size bounded by CPUs and environments)."""

    @property
    def closed(self) -> bool:
        """Whether ``close()`` was called."""

    def close(self) -> None:
        """``reset``, ``reset_one``, ``step``, ``set_study_disturbance`` and
        ``reset_from_state`` raise EnvClosedError from now on (idempotent)."""
    def obs_names(self) -> list[str]:
        """Names of the observation components."""

    def action_names(self) -> list[str]:
        """Names of the action components."""

    @staticmethod
    def base_obs_names() -> list[str]:
        """Names of the observation components before the previous action."""

    @staticmethod
    def action_sets() -> list[tuple[str, list[str]]]:
        """``(action set name, action names)`` for every action set."""

    @staticmethod
    def reward_term_names() -> list[str]:
        """Names of the reward terms, in the order of ``info["reward_terms"]`` columns."""

    @staticmethod
    def step_info_keys() -> list[str]:
        """The info entries after the reward terms, in the infos' order."""

    def timing(self) -> tuple[int, int, float]:
        """RK4 steps per control step, control steps per episode, and env 0's hover
        wingbeat period (s): the trimmed one, in which study disturbances are timed."""

    def reset(self, seeds: list[int] | None = None) -> _F32:
        """Resets all environments (``seeds``: one each, or None to continue each stream);
        returns the observations ``(num_envs, obs_dim)`` float32."""

    def reset_masked(self, mask: list[bool], seeds: list[int | None]) -> _F32:
        """Resets the envs where ``mask`` is true, in parallel (``seeds``: one per env, an
        int or None to continue its stream); returns the observations
        ``(num_envs, obs_dim)``, rows of the other envs zero."""

    def reset_one(self, index: int, seed: int | None = None) -> _F32:
        """Resets environment ``index`` only; returns its observation ``(obs_dim,)``."""

    def set_study_disturbance(self, index: int, name: str, start_wingbeat: float) -> None:
        """Replaces environment ``index``'s disturbances with one of the study's six pulses
        starting ``start_wingbeat`` (finite, >= 0) hover wingbeats after the episode's start
        (trimmed period: a whole number starts at the stroke phase of the start). A bad
        index raises InvalidIndexError; a bad time ConfigError."""

    def perturb_start(self, index: int, delta: Sequence[float]) -> npt.NDArray[np.float32]:
        """Displace env ``index``'s start right after its reset by ``delta`` (12 values:
        u v w in U, p q r in U/c̄, roll pitch yaw in rad, X Y Z in R); its new observation."""

    def step(self, actions: _FloatArray) -> tuple[_F32, _F64, _Bool, _Bool, dict[str, Any]]:
        """Steps every environment with ``actions`` ``(num_envs, action_dim)`` float32 or
        float64, C-contiguous (else InvalidActionError; nothing is stepped). Returns
        ``(obs, reward, terminated, truncated, info)``; ``info`` holds arrays:
        ``final_obs`` ``(num_envs, obs_dim)`` (rows valid where ``reset``), ``reset`` (reset
        within the step), ``autoreset_step`` (reset instead of stepped), ``diverged``,
        ``reward_terms`` ``(num_envs, 6)``, ``tilt_deg``, ``position_error_r``,
        ``wingbeats``, ``termination_reason`` (uint8 indices into
        ``TERMINATION_REASONS``; a ``max_episode_steps`` truncation keeps the task's
        reason, as Gymnasium's ``TimeLimit`` does), ``state`` ``(num_envs, 13)`` (the true
        body state, SI, ``STATE_NAMES``) and ``linear_state`` ``(num_envs, 12)`` (the same
        as the analyses' states, ``linear_state_names()``, position relative to the
        target). Rows describe the step before any autoreset; an ``autoreset_step`` row
        holds zeros, reason none and the new episode's first state."""

    def step_infos(
        self, actions: _FloatArray, info: str, single: bool = False
    ) -> tuple[_F32, Any, Any, Any, dict[str, Any] | None, dict[str, Any] | None, _F32 | None]:
        """Steps like :meth:`step`, the env wrappers' info ready-made in info mode ``info``
        (``"full"``, ``"flat"``, ``"episode"``; else ConfigError naming ``info``):
        ``(obs, reward, terminated, truncated, info, raw, own_obs)``, ``own_obs`` a second
        copy of the observations for the caller to keep (None with ``single``).
        ``single=True`` (a batch of one only, else ConfigError naming ``single``): reward
        and flags Python scalars, ``info`` the single env's dict, ``raw`` None. Else arrays
        as :meth:`step` returns them and ``info`` the batched info ``SyncVectorEnv`` builds
        when every env contributes one (``{}`` when none does) and none reset within the
        step; otherwise ``info`` None and ``raw`` the arrays of :meth:`step`. The batched
        info's masks are arrays of their own; observations, reward, flags and the info's
        arrays are views of one buffer per step, which a later step fills again once no
        one else references it."""

    def step_list(
        self, actions: _FloatArray, info: str
    ) -> tuple[_F32, np.ndarray, np.ndarray, list[dict[str, Any]], np.ndarray]:
        """Steps like :meth:`step` and returns what a stable-baselines3 ``VecEnv``'s
        ``step_wait`` returns, infos in info mode ``info``: ``(obs, reward, dones, infos,
        reset)``, ``reward`` float32, ``dones`` terminated or truncated, ``infos`` one dict
        per env (the single env's info, then ``TimeLimit.truncated``, then for an env reset
        within the step ``terminal_observation``, its final observation) and ``reset`` the
        envs reset within the step."""

    def states(self) -> _F64:
        """The true body states now ``(num_envs, 13)`` (SI, ``STATE_NAMES``)."""

    def linear_states(self) -> _F64:
        """The true body states now as the analyses' 12 states ``(num_envs, 12)``."""

    @staticmethod
    def linear_state_names() -> list[str]:
        """Columns of ``info["linear_state"]``: ``u v w p q r roll pitch yaw X Y Z``."""

    def task_spec(self) -> dict[str, Any]:
        """``task_spec`` of environment 0's configuration."""

    def positions(self, index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Env ``index``'s centre of mass, target and flower (or None), inertial, m."""
        ...
    def pose(self, index: int) -> dict[str, Any]:
        """Render data of environment ``index``: ``state`` (13), ``wing_angles_rad``
        ``[right, left]`` × (φ, θ, α), ``time_s``, and the geometry in metres
        (``segments``, ``long_axis``, ``hinge_right_m``, ``hinge_left_m``,
        ``body_from_stroke_plane``, ``wing_outline_m``)."""

    def episode_start_state(self, index: int) -> bytes:
        """The random streams at the start of env ``index``'s current episode."""

    @property
    def control_period_s(self) -> float:
        """Length of a control step in simulated time, s."""

    def set_render_substeps(self, per_step: int) -> None:
        """Records ``per_step`` evenly spaced poses in every control step of every env
        (``frames``); 0 stops. ConfigError if it does not divide the RK4 steps of a step."""

    def frames(self, index: int) -> list[dict[str, Any]]:
        """The poses recorded during env ``index``'s last control step: dicts ``time_s``,
        ``state`` (13), ``wing_angles_rad`` ``[right, left]`` × (φ, θ, α)."""

    def pose_sample(self, index: int) -> dict[str, Any]:
        """Env ``index``'s pose now, as one of ``frames``."""

    def snapshot(self, index: int) -> bytes:
        """Everything that changes in env ``index`` during its episode: ``restore`` on a
        batch of the same configurations continues it bit for bit."""

    def restore(self, index: int, snapshot: bytes, ended: bool) -> None:
        """Puts env ``index`` into the state of a ``snapshot`` (``ended``: its episode had
        ended and it was not reset since). InvalidStateError if malformed, of another
        configuration or holding a value no episode of this env reaches; nothing changes."""

    def restore_all(self, snapshots: Sequence[bytes], ended: Sequence[bool]) -> None:
        """Every env from its snapshot, all or nothing: one snapshot and one ``ended`` flag
        per env (else InvalidStateError naming ``snapshots`` / ``ended``); any snapshot
        ``restore`` refuses is an InvalidStateError and changes nothing."""

    def reset_from_state(self, index: int, state: bytes) -> npt.NDArray[np.float32]:
        """Reset env ``index`` into the episode of an ``episode_start_state``."""

    def _debug_panic(self) -> None:
        """Test hook: panics inside this object; raises InternalError, and every later
        call on the object raises InternalError too."""

    def __deepcopy__(self, memo: Any) -> BatchEnv: ...

# --- sensitivities of a periodic orbit (rust/analysis/sensitivity.rs) ----------------------

# A kinematics target ``(frequency_hz, right, left)``, the wing modifiers as dicts (see
# ``Simulator.blend_kinematics``).
_Target = tuple[float, Mapping[str, float] | None, Mapping[str, float] | None]

def monodromy(
    simulator: Simulator,
    states: list[str],
    epsilons: list[float],
    steps: int | None = None,
    threads: int | None = None,
    rows: list[str] | None = None,
) -> _F64:
    """Monodromy matrices of the orbit ``simulator`` sits on (its instant is the section)
    over ``states`` (names among ``u v w p q r roll pitch yaw X Y Z``; table N units, the
    attitude part a body-axis rotation vector), by central differences with each step of
    ``epsilons``; ``steps`` RK4 steps make the map (default one wingbeat); ``rows`` the
    states of the rows (default ``states``). Columns run on a pool of ``threads`` threads
    (default: the CPUs), GIL released. Returns ``(len(epsilons), len(rows), n)``.
    ``steps`` is an integer in [1, ``KERNEL_MAX_WINGBEATS`` wingbeats of steps] and
    ``threads`` >= 1 (at most the CPUs are used), else ConfigError naming them, before any
    allocation."""

def orbit_jacobians(
    simulator: Simulator,
    state_epsilon: float,
    action_epsilon: float,
    actions: Sequence[tuple[_Target, _Target]] = ...,
    nominal: _Target | None = None,
    steps: int | None = None,
    threads: int | None = None,
    abdomen: Sequence[tuple[tuple[float, float], tuple[float, float]]] = ...,
    config: str | None = None,
    frequency_hz: float | None = None,
) -> tuple[_F64, _F64, _F64]:
    """Instantaneous Jacobians of the state derivative along one wingbeat (``steps`` RK4
    sample instants, default one wingbeat) of the orbit ``simulator`` sits on, per
    wingbeat in table N units: ``∂f/∂x`` (displacement frozen) and, for ``actions[i] =
    (plus, minus)`` (the kinematics of ±``action_epsilon`` of action i), ``∂f/∂a``;
    ``nominal`` the zero action's kinematics (required with actions). Returns ``(J, JB,
    mean)``: ``(steps, 12, 12)``, ``(steps, 12, m)``, the orbit's mean derivative ``(12,)``.
    ``abdomen[i] = ((pitch_rad, yaw_rad) plus, (pitch_rad, yaw_rad) minus)``: the abdomen
    held at those angles for action i's columns (empty: the abdomen at rest). Or
    ``config``, a JSON ``EnvConfig``: the action columns of its action set and ranges as
    the env maps them, about the unmodified kinematics at ``frequency_hz`` (default: the
    simulator model's); then no ``actions``, ``nominal`` or ``abdomen``.
    ``steps`` and ``threads`` are bounded as for :func:`monodromy`."""

# --- the task as the core defines it (rust/env/, rust/python/task.rs) ----------------------

def task_spec(config: str) -> dict[str, Any]:
    """What an env of the JSON ``EnvConfig`` ``config`` does: ``action_set``,
    ``action_names``, ``actions`` (per action ``name``, ``range_field``, ``range``,
    ``default_range``, ``unit``), ``obs_names``, ``steps_per_wingbeat``,
    ``steps_per_control``, ``control_period_wingbeats``, ``max_control_steps``,
    ``termination`` (``max_tilt_deg``, ``max_position_error_r``, ``max_wingbeats``) and
    ``termination_reasons``; a cruise configuration adds ``cruise_trim`` (the trim
    ``variables`` and ``free_pitch`` the core trims the schedule's speeds with).
    ConfigError for an invalid configuration."""

def action_sets() -> dict[str, list[dict[str, Any]]]:
    """Every action set's mapping (``task_spec``'s ``actions``) with the default ranges."""

def action_to_kinematics(
    config: str, action: Sequence[float], frequency_hz: float
) -> tuple[float, dict[str, float], dict[str, float], tuple[float, float] | None]:
    """``(frequency_hz, right, left, abdomen)`` the env's action mapping of ``config``
    makes of ``action`` (entries clipped to [−1, 1]) about the unmodified kinematics at
    ``frequency_hz``: wing modifiers as for ``Simulator.blend_kinematics``, and the
    abdomen's ``(pitch_rad, yaw_rad)`` or None. InvalidActionError for a wrong length or a
    non-finite entry."""

# --- the core's rotation conventions (rust/math.rs) -----------------------------------------

def quat_from_euler_321(yaw: float, pitch: float, roll: float) -> _F64:
    """Body → inertial unit quaternion ``[w, x, y, z]`` of the 3-2-1 Euler angles (rad)."""

def euler_321_from_quat(q: _FloatArray) -> _F64:
    """3-2-1 Euler angles ``[yaw, pitch, roll]`` (rad) of quaternions ``(…, 4)``; returns
    ``(…, 3)``."""

def quat_rotate(q: _FloatArray, v: _FloatArray) -> _F64:
    """``R(q) v``: body → inertial rotation of ``v`` (``(3,)`` or ``(…, 3)``) by the
    quaternions ``q`` ``(…, 4)``; returns ``(…, 3)``."""
