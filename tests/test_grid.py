"""``hawkmoth grid``: an analysis over a grid of model overrides, in-process and on Ray."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hawkmoth_gym import ConfigError, cli
from hawkmoth_gym.analyses.trim import run_trim
from hawkmoth_gym.model import DEFAULT_MODEL, ModelSpec
from hawkmoth_gym.scale.grid import (
    Param,
    grid_points,
    parse_param,
    plot_grid,
    root_locus,
    run_grid,
)


def test_parse_param() -> None:
    p = parse_param("body.body_angle_deg=30:40:5")
    assert p == Param("body.body_angle_deg", (30.0, 35.0, 40.0))
    # the stop is included when the steps land on it despite rounding
    assert parse_param("x.y=0:0.3:0.1").values == (0.0, 0.1, 0.2, 0.3)
    assert parse_param("x.y=0:1:0.4").values == (0.0, 0.4, 0.8)
    assert parse_param("x.y=1,2.5").values == (1.0, 2.5)
    for bad in ("x.y", "x.y=1:2", "x.y=2:1:1", "x.y=0:1:0", "x.y=a:b:c", "=1:2:1", "x.y=nan"):
        with pytest.raises(ConfigError) as err:
            parse_param(bad)
        assert err.value.field == "param"


def test_grid_points_last_parameter_fastest() -> None:
    pts = grid_points([Param("a.b", (1.0, 2.0)), Param("c.d", (3.0, 4.0, 5.0))])
    assert len(pts) == 6
    assert pts[0] == {"a.b": 1.0, "c.d": 3.0}
    assert pts[1] == {"a.b": 1.0, "c.d": 4.0}
    assert pts[-1] == {"a.b": 2.0, "c.d": 5.0}
    with pytest.raises(ConfigError):
        grid_points([Param("a.b", (1.0,)), Param("a.b", (2.0,))])


def test_trim_grid_points_are_the_analysis_with_the_override() -> None:
    """Every point's result is ``hawkmoth trim --set KEY=VALUE``'s own JSON; the frequency
    that trims the hover rises with the abdomen's mass."""
    grid = run_grid("trim", [parse_param("body.abdomen.mass_mg=800:900:100")], progress=False)
    assert grid["analysis"] == "trim" and grid["params"] == ["body.abdomen.mass_mg"]
    assert [p["values"] for p in grid["points"]] == [
        {"body.abdomen.mass_mg": 800.0},
        {"body.abdomen.mass_mg": 900.0},
    ]
    f = [p["result"]["frequency_hz"] for p in grid["points"]]
    assert f[1] > f[0] * 1.01
    own = run_trim(model=ModelSpec(overrides=(("body.abdomen.mass_mg", 900.0),)))
    assert grid["points"][1]["result"]["trim"] == own["trim"]
    assert grid["points"][1]["result"]["model"]["overrides"] == {"body.abdomen.mass_mg": 900.0}


def test_unknown_key_fails_before_running() -> None:
    with pytest.raises(ConfigError) as err:
        run_grid("trim", [parse_param("body.nope=1:2:1")], progress=False)
    assert err.value.field == "body.nope"
    assert cli.main(["grid", "trim", "--param", "body.nope=1:2:1"]) == 2


def _floquet_grid_cli(tmp_path: Path, *params: str) -> dict:
    """``hawkmoth grid floquet --param P ... --json --plot`` into ``tmp_path`` (figures in
    ``tmp_path/fig``); checks the exit status and returns the JSON written."""
    out = tmp_path / "grid.json"
    args = ["grid", "floquet"]
    for param in params:
        args += ["--param", param]
    assert cli.main([*args, "--json", str(out), "--plot", str(tmp_path / "fig")]) == 0
    return json.loads(out.read_text())


def test_cli_floquet_map(tmp_path: Path) -> None:
    """Two parameters: the JSON of CLI.md "Additions" and a stability map per metric."""
    data = _floquet_grid_cli(
        tmp_path, "body.body_angle_deg=30:40:10", "body.stroke_plane_angle_deg=10:20:10"
    )
    assert data["analysis"] == "floquet"
    assert data["params"] == ["body.body_angle_deg", "body.stroke_plane_angle_deg"]
    assert len(data["points"]) == 4
    for p in data["points"]:
        r = p["result"]
        assert r["spectral_radius"] == max(m["multiplier_abs"] for m in r["modes"])
        assert "elapsed_s" not in r
        assert r["model"]["overrides"] == p["values"]
    # the hover is unstable over the whole (small) map, as at the default attitude
    assert all(not p["result"]["stable"] for p in data["points"])
    radii = {p["result"]["spectral_radius"] for p in data["points"]}
    assert len(radii) == 4  # each point is a different model
    assert sorted(f.name for f in (tmp_path / "fig").glob("*.png")) == [
        "grid_floquet_0.png",
        "grid_floquet_1.png",
    ]


def test_line_plot_for_one_parameter(tmp_path: Path) -> None:
    grid = run_grid("trim", [parse_param("body.body_angle_deg=30,40")], progress=False)
    paths = plot_grid(grid, tmp_path)
    assert paths and all(p.stat().st_size > 1000 for p in paths)


@pytest.mark.ray
def test_ray_tasks_equal_in_process(ray_local) -> None:
    """The same grid as Ray tasks (one CPU each) gives the same document."""
    params = [parse_param("body.body_angle_deg=30:40:10"), parse_param("wing.mass_mg=45,50")]
    local = run_grid("floquet", params, progress=False)
    remote = run_grid("floquet", params, address="local", progress=False)
    assert remote["address"] == "local" and local["address"] is None
    assert remote["points"] == local["points"]
    assert ray_local.is_initialized()  # an existing Ray is used and left running
    assert {n["NodeManagerAddress"] for n in ray_local.nodes()} == {"127.0.0.1"}


@pytest.mark.ray
def test_cli_address_local(ray_local, tmp_path: Path) -> None:
    out, ref = tmp_path / "ray.json", tmp_path / "local.json"
    args = ["grid", "trim", "--param", "wing.mass_mg=45,50", "--set", "body.body_angle_deg=33"]
    assert cli.main([*args, "--address", "local", "--json", str(out)]) == 0
    assert cli.main([*args, "--json", str(ref)]) == 0
    a, b = json.loads(out.read_text()), json.loads(ref.read_text())
    assert a["points"] == b["points"]
    assert a["model"] == {"preset": "default", "overrides": {"body.body_angle_deg": 33}}
    assert a["points"][0]["result"]["model"]["overrides"] == {
        "body.body_angle_deg": 33,
        "wing.mass_mg": 45.0,
    }


def test_a_failed_point_is_recorded_and_exits_1(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """A point whose analysis fails (here a trim made to raise NotConvergedError at one
    value) keeps the grid going: ``"result": null`` and ``"error"``, exit code 1."""
    from hawkmoth_gym import NotConvergedError
    from hawkmoth_gym.analyses import trim as trim_analysis

    real = trim_analysis.run_trim

    def flaky(*args, model=DEFAULT_MODEL, **kwargs):
        if dict(model.overrides).get("body.body_angle_deg") == 40.0:
            raise NotConvergedError("made to fail")
        return real(*args, model=model, **kwargs)

    monkeypatch.setattr(trim_analysis, "run_trim", flaky)
    out = tmp_path / "g.json"
    rc = cli.main(["grid", "trim", "--param", "body.body_angle_deg=30,40", "--json", str(out)])
    assert rc == 1
    points = json.loads(out.read_text())["points"]
    assert points[0]["result"]["converged"] is True
    assert points[1]["result"] is None and "made to fail" in points[1]["error"]


def test_threads_follow_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    """Inside a Ray worker the rayon pool takes the CPUs Ray assigned: RAYON_NUM_THREADS,
    else OMP_NUM_THREADS (which Ray sets), else the CPUs of the process."""
    import os

    from hawkmoth_gym.vector import default_threads

    monkeypatch.delenv("RAYON_NUM_THREADS", raising=False)
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    assert default_threads() == len(os.sched_getaffinity(0))
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    assert default_threads() == 3
    monkeypatch.setenv("RAYON_NUM_THREADS", "1")
    assert default_threads() == 1
    monkeypatch.setenv("RAYON_NUM_THREADS", "0")  # not a thread count: the next one
    assert default_threads() == 3


def _more_than_one_cpu() -> None:
    import os

    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("one CPU: a BLAS pool has one thread anyway, the limit cannot show")


def test_in_process_points_run_with_one_blas_thread(monkeypatch: pytest.MonkeyPatch) -> None:
    """Inside every in-process point each BLAS pool has one thread; around the grid the
    pools keep their size (numpy's and scipy's OpenBLAS have one thread per CPU)."""
    pytest.importorskip("threadpoolctl")
    _more_than_one_cpu()
    from hawkmoth_gym.scale import grid as grid_module
    from hawkmoth_gym.scale.blas import blas_threads

    before = blas_threads()
    assert before and max(before.values()) > 1, before
    seen: list[dict[str, int] | None] = []
    real = grid_module.run_point

    def recording(*args, **kwargs):
        seen.append(blas_threads())
        return real(*args, **kwargs)

    monkeypatch.setattr(grid_module, "run_point", recording)
    run_grid("trim", [parse_param("body.body_angle_deg=30,40")], progress=False)
    assert len(seen) == 2
    for threads in seen:
        assert threads and set(threads) == set(before) and set(threads.values()) == {1}
    assert blas_threads() == before


@pytest.mark.ray
def test_ray_points_run_with_one_blas_thread(ray_local) -> None:
    """The task grid points run in (``point_task``): its BLAS pools have one thread, and
    its process started with the thread variables set (before numpy loaded its BLAS)."""
    pytest.importorskip("threadpoolctl")
    _more_than_one_cpu()
    import os

    from hawkmoth_gym.scale.blas import THREAD_ENV_VARS, blas_threads
    from hawkmoth_gym.scale.grid import point_task

    task = point_task(ray_local)
    threads = ray_local.get(task.remote(blas_threads), timeout=300)
    assert threads and set(threads.values()) == {1}, threads

    def environment() -> dict[str, str | None]:
        return {k: os.environ.get(k) for k in THREAD_ENV_VARS}

    assert ray_local.get(task.remote(environment), timeout=300) == {
        "OMP_NUM_THREADS": "1",
        "OPENBLAS_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
        "RAYON_NUM_THREADS": "1",
    }


def test_speed_is_the_trims_forward_speed_not_a_model_key() -> None:
    """``speed`` sets the stage's ``speed_mps``: each point is ``hawkmoth trim --speed V``,
    the model untouched; the speed is not a parameter of damping."""
    grid = run_grid("trim", [parse_param("speed=0:1:1")], progress=False)
    r0, r1 = (p["result"] for p in grid["points"])
    assert [r0["speed_mps"], r1["speed_mps"]] == [0.0, 1.0]
    assert r0["model"]["overrides"] == {} == r1["model"]["overrides"]
    assert r0["trim"] == run_trim()["trim"]
    assert r1["trim"] == run_trim(speed_mps=1.0)["trim"]
    with pytest.raises(ConfigError) as err:
        run_grid("damping", [parse_param("speed=0:1:1")], progress=False)
    assert err.value.field == "param"


def test_floquet_across_speed_root_locus(tmp_path: Path) -> None:
    """Floquet multipliers of each trimmed orbit; the tracks follow each multiplier across
    speed, the V = 0 point is the hover analysis, and the root-locus figure is drawn."""
    data = _floquet_grid_cli(tmp_path, "speed=0,1")
    hover, fwd = (p["result"] for p in data["points"])
    assert hover["speed_mps"] == 0.0 and fwd["speed_mps"] == 1.0
    assert hover["multipliers"] != fwd["multipliers"]
    locus = data["root_locus"]
    assert len(locus["tracks"]) == len(hover["multipliers"])
    for track in locus["tracks"]:
        assert [q["speed_mps"] for q in track] == [0.0, 1.0]
        assert track[0]["symmetry_class"] in ("longitudinal", "lateral", "mixed")
    # each speed's multipliers appear once across the tracks
    for k, r in enumerate((hover, fwd)):
        got = sorted((q[k]["multiplier"]["re"], q[k]["multiplier"]["im"]) for q in locus["tracks"])
        assert got == sorted((z["re"], z["im"]) for z in r["multipliers"])
    for e in locus["events"]:
        assert e["between_mps"] == [0.0, 1.0]
    assert (tmp_path / "fig" / "grid_floquet_root_locus.png").stat().st_size > 5000


def test_root_locus_events_on_a_synthetic_grid() -> None:
    """A pair that goes real and a real multiplier crossing the unit circle."""

    def point(v: float, mus: list[complex]) -> dict:
        modes = [
            {
                "multiplier": {"re": z.real, "im": abs(z.imag)},
                "symmetry_class": "longitudinal",
                "dominant_states": ["u"],
            }
            for z in mus
        ]
        return {
            "values": {"speed": v},
            "result": {"multipliers": [{"re": z.real, "im": z.imag} for z in mus], "modes": modes},
        }

    grid = {
        "points": [
            point(0.0, [complex(0.5, 0.2), complex(0.5, -0.2), 0.9]),
            point(1.0, [0.55, 0.45, 1.1]),
        ]
    }
    events = root_locus(grid)["events"]
    kinds = sorted(e["kind"] for e in events)
    assert kinds == ["leaves the unit circle", "oscillatory to real"]
    crossing = next(e for e in events if "circle" in e["kind"])
    assert abs(crossing["speed_mps"] - 0.5) < 1e-12
