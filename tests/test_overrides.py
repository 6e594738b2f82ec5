"""Model presets and ``--set KEY=VALUE`` overrides (hawkmoth_gym/model.py) on the analyses."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hawkmoth_gym import ConfigError, cli
from hawkmoth_gym._core import Simulator
from hawkmoth_gym.analyses.trim import model_toml, run_trim
from hawkmoth_gym.model import (
    DEFAULT_MODEL,
    ModelSpec,
    parse_set,
    parse_value,
    preset_document,
    presets,
)
from hawkmoth_gym.stages import damping, floquet, trim


def test_values_are_toml_scalars() -> None:
    assert parse_value("20") == 20 and isinstance(parse_value("20"), int)
    assert parse_value("0.5") == 0.5
    assert parse_value("true") is True
    assert parse_value('"x y"') == "x y"
    assert parse_value("sinusoidal") == "sinusoidal"
    assert parse_set("body.body_angle_deg=30") == ("body.body_angle_deg", 30)
    with pytest.raises(ConfigError) as err:
        parse_set("body.body_angle_deg")
    assert err.value.field == "set"
    with pytest.raises(ConfigError):
        parse_value("[1, 2]")


def test_the_default_model_is_untouched() -> None:
    """No preset change and no override: the analyses' model text is what it was."""
    assert DEFAULT_MODEL.apply("[integration]\nsteps_per_wingbeat = 160\n") == (
        "[integration]\nsteps_per_wingbeat = 160\n"
    )
    assert "default" in presets()
    assert preset_document("default") == {}
    with pytest.raises(ConfigError) as err:
        preset_document("no_such_preset")
    assert err.value.field == "preset"


def test_an_override_reaches_the_core() -> None:
    spec = ModelSpec(overrides=(("body.body_angle_deg", 30.0), ("wing.mass_mg", 50)))
    cfg = Simulator(model_toml("measured", 160, spec)).config()
    assert "body_angle_deg = 30.0" in cfg
    assert "mass_mg = 50" in cfg
    assert "steps_per_wingbeat = 160" in cfg


def test_unknown_key_names_the_field() -> None:
    with pytest.raises(ConfigError) as err:
        model_toml("measured", 160, ModelSpec(overrides=(("body.no_such_field", 1.0),)))
    assert err.value.field == "body.no_such_field"
    assert "body_angle_deg" in str(err.value)  # the known fields are listed
    with pytest.raises(ConfigError) as err:
        model_toml("measured", 160, ModelSpec(overrides=(("body", 1.0),)))
    assert err.value.field == "body"
    # a known field with a bad value: the core's validation, typed too
    with pytest.raises(ConfigError):
        model_toml("measured", 160, ModelSpec(overrides=(("body.length_mm", -1.0),)))


def test_heavier_body_trims_at_a_higher_frequency() -> None:
    """More weight at the same kinematics needs more lift: the trimmed wingbeat frequency
    (a trim variable; lift ∝ f²) rises, by about half the relative mass change."""
    base = run_trim()
    spec = ModelSpec(overrides=(("body.abdomen.mass_mg", 843.67 * 1.2),))
    heavy = run_trim(model=spec)
    assert base["converged"] and heavy["converged"]
    assert heavy["model"] == {
        "preset": "default",
        "overrides": {"body.abdomen.mass_mg": 843.67 * 1.2},
    }
    assert base["model"] == {"preset": "default", "overrides": {}}
    total = 34.01 + 481.98 + 843.67 + 2 * 48.33  # body parts and two wings, mg
    ratio = heavy["frequency_hz"] / base["frequency_hz"]
    assert ratio > 1.02
    # lift ∝ f² ⇒ f ∝ √W roughly (the wing inertia and the mean flow move it a little)
    expected = ((total + 0.2 * 843.67) / total) ** 0.5
    assert abs(ratio - expected) < 0.03, (ratio, expected)


def test_cli_set_changes_trim_and_is_recorded(tmp_path: Path) -> None:
    path = tmp_path / "trim.json"
    assert cli.main(["trim", "--set", "body.body_angle_deg=30", "--json", str(path)]) == 0
    data = json.loads(path.read_text())
    assert data["model"] == {"preset": "default", "overrides": {"body.body_angle_deg": 30}}
    default = run_trim()
    assert data["trim"]["phi_a0"] != pytest.approx(default["trim"]["phi_a0"], rel=1e-3)


def test_cli_unknown_key_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["trim", "--set", "body.no_such_field=1"]) == 2
    assert "body.no_such_field" in capsys.readouterr().err


def test_every_analysis_takes_the_options() -> None:
    parser = cli.build_parser()
    for name in ("trim", "damping", "modes", "floquet"):
        args = parser.parse_args([name, "--preset", "default", "--set", "wing.mass_mg=50"])
        assert args.model_set == ["wing.mass_mg=50"]
    assert trim.Config().model == DEFAULT_MODEL
    assert damping.Config().model == DEFAULT_MODEL
    assert floquet.Config().model == DEFAULT_MODEL
    with pytest.raises(SystemExit):
        parser.parse_args(["trim", "--preset", "no_such_preset"])


def test_damping_runs_the_overridden_model() -> None:
    """The damping experiment's model (sinusoidal kinematics) takes the override on top of
    its own settings, and its JSON says which model ran."""
    from hawkmoth_gym.analyses.damping import damping_config

    spec = ModelSpec(overrides=(("wing.mass_mg", 60),))
    cfg = damping_config(model=spec)
    assert "mass_mg = 60" in cfg and 'kind = "sinusoidal"' in cfg
    assert damping_config() != cfg
    r = damping.run(damping.Config(wingbeats=4, progress=False, figures=False, model=spec), {})
    assert r.data["model"]["overrides"] == {"wing.mass_mg": 60}
