"""Writes results/REPORT.md from the results of `make demo` (bench and first flight)."""

from __future__ import annotations

import json
from pathlib import Path

OUT = Path("results")


def main() -> None:
    bench = json.loads((OUT / "bench.json").read_text())
    flight = json.loads((OUT / "first_flight.json").read_text())
    lines = [
        "# hawkmoth-gym report",
        "",
        f"Machine: {bench['machine']['cpu']}, {bench['threads']} threads; {bench['date']}.",
        "",
        "## Throughput (`hawkmoth bench`)",
        "",
        "| what | rate |",
        "|---|---|",
        f"| RK4 step, one thread | {bench['rk4_steps_per_s_single']:,.0f} steps/s "
        f"({bench['rk4_step_us']:.2f} µs) |",
        f"| single env through Python | {bench['env_steps_per_s_single']:,.0f} steps/s |",
    ]
    for n, rate in bench["vec_env_steps_per_s"].items():
        lines.append(f"| native vector env, N = {n} | {rate:,.0f} env-steps/s |")
    for n, rate in bench["sync_vector_env_steps_per_s"].items():
        lines.append(f"| gymnasium SyncVectorEnv, N = {n} | {rate:,.0f} env-steps/s |")
    lines += [
        "",
        f"One env step = {bench['rk4_steps_per_env_step']} RK4 steps (one half-stroke).",
        "",
        "## First flight (open loop, measured kinematics, untrimmed)",
        "",
        "![first flight](first_flight.png)",
        "",
        "| | u (U) | w (U) | q (U/c̄) | pitch (°) |",
        "|---|---|---|---|---|",
    ]
    for label, key in (
        ("undisturbed", "undisturbed_final"),
        ("longitudinal_1 pulse", "disturbed_final"),
    ):
        v = flight[key]
        lines.append(
            f"| {label}, after {flight['wingbeats']} wingbeats | {v['u']:.3f} | "
            f"{v['w']:.3f} | {v['q']:.3f} | {v['pitch_deg']:.1f} |"
        )
    lines += [
        "",
        "Untrimmed, the moth pitches nose-up and falls within a few wingbeats: the hover",
        "reference needs the trim of `hawkmoth trim`, and holding it against gusts needs a",
        "controller.",
        "",
    ]
    (OUT / "REPORT.md").write_text("\n".join(lines))
    print(f"wrote {OUT / 'REPORT.md'}")


if __name__ == "__main__":
    main()
