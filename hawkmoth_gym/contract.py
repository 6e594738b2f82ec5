"""The JSON keys of the ``hawkmoth`` subcommands (shared/spec/CLI.md), and a checker.

Keys and units are a contract: scripts read them; extra keys are allowed, a missing one is a
breaking change. :func:`missing_keys` lists what a result lacks, as dotted paths.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from . import names as _names

#: ``hawkmoth trim``.
TRIM = frozenset(
    {
        "kinematics",
        "frequency_hz",
        "trim",
        "mean_velocity",
        "peak_to_peak",
        "lift_to_weight",
        "converged",
        "residual",
        "speed_mps",
        "mean_lift_coefficient",
        "aerodynamic_power_W",
    }
)
TRIM_VELOCITIES = frozenset({"u", "v", "w", "p", "q", "r"})
TRIM_PEAK_TO_PEAK = TRIM_VELOCITIES | {"X", "Y", "Z", "pitch_deg"}
#: ``hawkmoth damping``.
DAMPING = frozenset({"units", "t_half", "runs"})
DAMPING_T_HALF = frozenset({"u", "v", "w_ascending", "w_descending", "p", "q", "r"})
DAMPING_RUN = frozenset({"dof", "initial", "t_half", "main_frequency_over_f"})
#: ``hawkmoth modes``: per mode (keys ``longitudinal_1`` … ``lateral_3``).
MODE_NAMES = _names.MODE_NAMES
MODE = frozenset(
    {
        "disturbance",
        "short_window",
        "main_frequencies_hz",
        "diverged_at_wingbeat",
        # CLI.md "Additions": the initial phase and the wingbeat-averaged slow frequencies
        "initial",
        "slow_frequencies_hz",
    }
)
#: ``hawkmoth modes``: per state of ``initial`` (wingbeats; exactly one is a number).
MODE_INITIAL = frozenset({"t_half", "t_double"})
#: ``hawkmoth floquet``.
FLOQUET = frozenset({"multipliers", "modes"})
FLOQUET_MULTIPLIER = frozenset({"re", "im"})
FLOQUET_MODE = frozenset(
    {"multiplier_abs", "frequency_hz", "stable", "t_half", "t_double", "dominant_states"}
)
#: ``hawkmoth evaluate``.
EVALUATE = frozenset({"controller", "scenarios", "summary"})
EVALUATE_SCENARIO = frozenset(
    {"name", "survived_wingbeats", "survived", "rms_position_R", "max_tilt_deg"}
)
EVALUATE_SUMMARY = frozenset({"survival_rate", "mean_survived_wingbeats"})
#: ``hawkmoth bench``.
BENCH = frozenset(
    {"rk4_steps_per_s_single", "env_steps_per_s_single", "vec_env_steps_per_s", "threads"}
)


def _lacks(data: Any, keys: frozenset[str], path: str) -> list[str]:
    if not isinstance(data, Mapping):
        return [path or "(top level)"]
    return [f"{path}{k}" for k in sorted(keys - set(data))]


def missing_keys(subcommand: str, data: Mapping[str, Any]) -> list[str]:
    """The contract keys ``data`` (the JSON of ``hawkmoth <subcommand>``) lacks, as dotted
    paths; empty when it conforms."""
    out: list[str] = []
    if subcommand == "trim":
        out += _lacks(data, TRIM, "")
        if not out:
            out += _lacks(data["mean_velocity"], TRIM_VELOCITIES, "mean_velocity.")
            out += _lacks(data["peak_to_peak"], TRIM_PEAK_TO_PEAK, "peak_to_peak.")
    elif subcommand == "damping":
        out += _lacks(data, DAMPING, "")
        if not out:
            out += _lacks(data["t_half"], DAMPING_T_HALF, "t_half.")
            for i, run in enumerate(data["runs"]):
                out += _lacks(run, DAMPING_RUN, f"runs[{i}].")
    elif subcommand == "modes":
        out += _lacks(data, frozenset({"modes"}), "")
        if not out:
            out += _lacks(data["modes"], frozenset(MODE_NAMES), "modes.")
            for name in MODE_NAMES:
                if name in data["modes"]:
                    m = data["modes"][name]
                    out += _lacks(m, MODE, f"modes.{name}.")
                    for state, entry in (m.get("initial") or {}).items():
                        out += _lacks(entry, MODE_INITIAL, f"modes.{name}.initial.{state}.")
    elif subcommand == "floquet":
        out += _lacks(data, FLOQUET, "")
        if not out:
            for i, z in enumerate(data["multipliers"]):
                out += _lacks(z, FLOQUET_MULTIPLIER, f"multipliers[{i}].")
            for i, m in enumerate(data["modes"]):
                out += _lacks(m, FLOQUET_MODE, f"modes[{i}].")
    elif subcommand == "evaluate":
        out += _lacks(data, EVALUATE, "")
        if not out:
            for i, s in enumerate(data["scenarios"]):
                out += _lacks(s, EVALUATE_SCENARIO, f"scenarios[{i}].")
            out += _lacks(data["summary"], EVALUATE_SUMMARY, "summary.")
    elif subcommand == "bench":
        out += _lacks(data, BENCH, "")
    elif subcommand in ("sensitivity", "calibrate"):
        out += _lacks(data, SENSITIVITY, "")
        if not out:
            out += _lacks(data["balance"], BALANCE, "balance.")
            for i, p in enumerate(data["parameters"]):
                out += _lacks(p, SENSITIVITY_PARAMETER, f"parameters[{i}].")
    else:
        raise ValueError(f"no JSON contract for subcommand {subcommand!r}")
    return out


# `hawkmoth sensitivity` / `hawkmoth calibrate` (CLI.md "Additions"): both documents carry
# every key; sensitivity has nothing calibrated, its residual is the base model's trim's.
SENSITIVITY = frozenset({"balance", "parameters", "calibrated", "residual", "converged"})
BALANCE = frozenset({"Fx_W", "Fz_W", "My_Wc"})
SENSITIVITY_PARAMETER = frozenset({"name", "low", "high", "dFx_W", "dFz_W", "dMy_Wc"})
