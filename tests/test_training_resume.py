"""Atomic saves, exact resume and typed errors of the PPO training pipeline
(hawkmoth_gym/training_sb3.py, hawkmoth_gym/checkpoint.py): an interrupted save keeps the
previous model and normaliser pair, corrupted policies and checkpoints are typed errors
naming the file, an interrupted training resumes bit for bit (its learning curve too), and
the progress log is continued without rows past the checkpoint. Split from
tests/test_training.py (controllers, evaluation, smoke training)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
SMOKE = REPO / "hawkmoth_gym" / "data" / "configs" / "smoke.toml"


def test_training_config_error_is_a_hawkmoth_error(tmp_path: Path) -> None:
    from hawkmoth_gym import HawkmothError
    from hawkmoth_gym.training import TrainingConfigError, load_config

    assert issubclass(TrainingConfigError, HawkmothError)
    assert issubclass(TrainingConfigError, ValueError)
    bad = tmp_path / "bad.toml"
    bad.write_text("seed = [\n")
    with pytest.raises(TrainingConfigError, match=r"bad\.toml.*TOML"):
        load_config(bad)


def _tiny_model():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from hawkmoth_gym.sb3 import make_sb3_vec_env

    vn = VecNormalize(make_sb3_vec_env(2, seed=0, max_wingbeats=4.0))
    model = PPO("MlpPolicy", vn, n_steps=8, batch_size=16, seed=0, device="cpu")
    return model, vn


def _params(model) -> dict:
    return {k: v.detach().clone() for k, v in model.policy.state_dict().items()}


@pytest.mark.parametrize("fault", [KeyboardInterrupt, RuntimeError])
@pytest.mark.parametrize("where", ["model", "normalizer", "rename"])
def test_an_interrupted_save_keeps_the_previous_pair(
    tmp_path: Path, monkeypatch, fault: type, where: str
) -> None:
    """A KeyboardInterrupt inside torch.save or pickle.dump once left a
    truncated best/model.zip or a 0-byte vecnormalize.pkl beside a new model."""
    pytest.importorskip("stable_baselines3")
    import os
    import pickle

    import torch

    from hawkmoth_gym.controllers import PPOController
    from hawkmoth_gym.training import check_pair, save_pair

    model, vn = _tiny_model()
    best = tmp_path / "best"
    save_pair(model, vn, best)
    old = _params(model)
    old_mean = vn.obs_rms.mean.copy()
    # the next "best": other weights and statistics
    with torch.no_grad():
        for p in model.policy.parameters():
            p.add_(1.0)
    vn.obs_rms.mean += 5.0

    if where == "model":
        real = torch.save

        def bad_save(obj, f, *a, **k):
            real(obj, f, *a, **k)
            raise fault("inside torch.save")

        monkeypatch.setattr(torch, "save", bad_save)
    elif where == "normalizer":
        real_dump = pickle.dump

        def bad_dump(obj, fh, *a, **k):
            fh.write(b"\x80\x05partial")
            raise fault("inside pickle.dump")

        monkeypatch.setattr(pickle, "dump", bad_dump)
        _ = real_dump
    else:
        calls = {"n": 0}
        real_replace = os.replace

        def bad_replace(a, b):
            calls["n"] += 1
            if calls["n"] == 3:  # after the journal and the model: mid-commit
                raise fault("rename")
            return real_replace(a, b)

        monkeypatch.setattr(os, "replace", bad_replace)
    with pytest.raises(fault):
        save_pair(model, vn, best)
    monkeypatch.undo()

    check_pair(best)
    ctrl = PPOController.load(best / "model.zip")
    loaded = _params(ctrl.model)
    if where == "rename":  # committed: recovery completes the new pair
        want, want_mean = _params(model), vn.obs_rms.mean
    else:
        want, want_mean = old, old_mean
    for k, v in want.items():
        assert torch.equal(loaded[k], v), k
    np.testing.assert_array_equal(ctrl.normalizer.obs_rms.mean, want_mean)
    assert not [p for p in best.iterdir() if ".tmp-" in p.name]


def test_corrupted_policies_are_typed_errors_naming_the_file(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    from hawkmoth_gym import HawkmothError
    from hawkmoth_gym.atomic import MANIFEST, CorruptFileError
    from hawkmoth_gym.controllers import PPOController
    from hawkmoth_gym.training import save_pair

    model, vn = _tiny_model()
    d = save_pair(model, vn, tmp_path / "p")
    data = (d / "model.zip").read_bytes()
    # a truncated model (no manifest: a policy copied by hand)
    (d / MANIFEST).unlink()
    (d / "model.zip").write_bytes(data[: len(data) // 2])
    with pytest.raises(CorruptFileError, match=r"model\.zip") as err:
        PPOController.load(d / "model.zip")
    assert isinstance(err.value, HawkmothError) and err.value.path == d / "model.zip"
    (d / "model.zip").write_bytes(data)
    (d / "vecnormalize.pkl").write_bytes(b"")
    with pytest.raises(CorruptFileError, match=r"vecnormalize\.pkl"):
        PPOController.load(d / "model.zip")
    # with the manifest, a file of another save is refused before loading
    d2 = save_pair(model, vn, tmp_path / "q")
    (d2 / "model.zip").write_bytes(data[:-10] + b"0123456789")
    with pytest.raises(CorruptFileError, match=r"model\.zip.*does not match"):
        PPOController.load(d2 / "model.zip")


def test_the_sb3_batch_snapshot_continues_bit_for_bit() -> None:
    """The env half of exact resume: a batch restored from a snapshot (the core's
    snapshot of each env) steps exactly like the original, through autoresets."""
    from hawkmoth_gym.sb3 import make_sb3_vec_env

    rng = np.random.default_rng(5)
    kw = {"max_wingbeats": 3.0, "gust": "severe"}
    a = make_sb3_vec_env(4, seed=11, **kw)
    a.reset()
    acts = rng.uniform(-1, 1, (60, 4, 7)).astype(np.float32)
    resets = 0
    for t in range(23):
        a.step_async(acts[t])
        _, _, dones, _ = a.step_wait()
        resets += int(dones.sum())
    assert resets > 0  # some envs are in their second episode
    snap = a.snapshot()
    import pickle

    snap = pickle.loads(pickle.dumps(snap))
    b = make_sb3_vec_env(4, seed=999, **kw)  # other seeds: the snapshot decides
    obs_b = b.restore(snap)
    assert obs_b.shape == (4, a.observation_space.shape[0])
    for t in range(23, 60):
        for env in (a, b):
            env.step_async(acts[t])
        oa, ra, da, ia = a.step_wait()
        ob, rb, db, ib = b.step_wait()
        np.testing.assert_array_equal(oa, ob)
        np.testing.assert_array_equal(ra, rb)
        np.testing.assert_array_equal(da, db)
        for x, y in zip(ia, ib, strict=True):
            assert ("terminal_observation" in x) == ("terminal_observation" in y)


def _progress(run: Path) -> list[dict]:
    import csv

    with open(run / "logs" / "progress.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _logged_steps(run: Path) -> list[int]:
    return [int(r["time/total_timesteps"]) for r in _progress(run)]


def test_an_interrupted_training_resumes_bit_for_bit(
    tmp_path: Path, monkeypatch, capsys, same_training_run
) -> None:
    """Resume is exact: train N steps uninterrupted; train
    the same config, interrupted (KeyboardInterrupt) after the checkpoint at N/2, resume
    into the run directory: the final parameters, optimiser state and normaliser
    statistics are equal bit for bit, progress.csv is continued (not truncated), and
    resuming the last checkpoint (at total_timesteps) into a fresh --out works."""
    pytest.importorskip("stable_baselines3", reason="training needs stable-baselines3")
    torch = pytest.importorskip("torch", reason="training needs torch")
    from hawkmoth_gym import sb3
    from hawkmoth_gym.training import main as train_main

    threads = torch.get_num_threads()
    keep = {"checkpoint": {"freq": 1024, "keep": 3}}
    full, cut = tmp_path / "full", tmp_path / "cut"
    try:
        assert train_main(SMOKE, full, command=["test"], **keep) == 0
        # the same run, killed by Ctrl-C in the rollout after the checkpoint at 1024
        real = sb3.HawkmothSB3VecEnv.step_wait
        count = {"steps": 0}

        def interrupting(self):
            count["steps"] += self.num_envs
            if count["steps"] > 1024 + 8 * 20:
                raise KeyboardInterrupt
            return real(self)

        monkeypatch.setattr(sb3.HawkmothSB3VecEnv, "step_wait", interrupting)
        assert train_main(SMOKE, cut, command=["test"], **keep) == 130
        monkeypatch.undo()
        hint = capsys.readouterr().err.strip()
        assert hint.endswith(
            "resume exactly with --resume " + str(cut / "checkpoints" / "step_0000001024")
        )
        ckpts = sorted((cut / "checkpoints").glob("step_*"))
        assert [c.name for c in ckpts] == ["step_0000001024"]
        assert _logged_steps(cut) == [512, 1024]  # the two rollouts before the cut
        assert (cut / "learning_curve.png").is_file()  # drawn up to the interruption
        assert train_main(SMOKE, cut, ckpts[0], command=["test"], **keep) == 0
        same_training_run(full, cut)
        # progress.csv continued, not truncated
        assert _logged_steps(cut) == _logged_steps(full) == [512, 1024, 1536, 2048]
        # and the logged losses and episode statistics are the same (wall times aside)
        for ra, rb in zip(_progress(full), _progress(cut), strict=True):
            same = {k: v for k, v in ra.items() if not k.startswith("time/")}
            assert same == {k: rb.get(k) for k in same}
        log_full = json.loads((full / "training_log.json").read_text())
        log_cut = json.loads((cut / "training_log.json").read_text())
        assert log_cut["evaluations"] == log_full["evaluations"]
        assert log_cut["rollouts"] == log_full["rollouts"]  # the same episodes, too
        assert log_cut["best"] == log_full["best"]
        # the learning curve too, its clocks continued from the checkpoint's (not reset)
        curves = [json.loads((d / "learning_curve.json").read_text()) for d in (full, cut)]

        def scores(curve: list) -> list:
            return [{k: v for k, v in p.items() if k not in ("wall_s", "cpu_s")} for p in curve]

        assert scores(curves[0]) == scores(curves[1])
        walls = [p["wall_s"] for p in curves[1]]
        assert len(walls) == 2 and 0 < walls[0] < walls[1]
        state = json.loads((ckpts[0] / "state.json").read_text())
        assert walls[0] < state["wall_s"] < walls[1]

        # resuming the checkpoint at total_timesteps into a new directory (crashed with
        # AttributeError: 'TrainingCallback' object has no attribute 'model')
        last = sorted((full / "checkpoints").glob("step_*"))[-1]
        assert last.name == "step_0000002048"
        fresh = tmp_path / "fresh"
        assert train_main(SMOKE, fresh, last, command=["test"]) == 0
        meta = json.loads((fresh / "meta.json").read_text())
        assert meta["env_steps_this_run"] == 0 and meta["total_env_steps"] == 2048
        same_training_run(full, fresh)
        assert (fresh / "best" / "model.zip").is_file()
    finally:
        torch.set_num_threads(threads)


def test_a_corrupted_checkpoint_is_one_line_and_exit_2(tmp_path: Path, capsys) -> None:
    pytest.importorskip("stable_baselines3")
    from hawkmoth_gym.atomic import MANIFEST
    from hawkmoth_gym.training import main as train_main
    from hawkmoth_gym.training import save_pair

    model, vn = _tiny_model()
    ck = save_pair(model, vn, tmp_path / "checkpoints" / "step_0000000016")
    (ck / MANIFEST).unlink()
    data = (ck / "model.zip").read_bytes()
    (ck / "model.zip").write_bytes(data[:100])
    assert train_main(SMOKE, tmp_path / "out", ck, command=["t"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "CorruptFileError" in err and "model.zip" in err
    assert train_main(SMOKE, tmp_path / "out", tmp_path / "nowhere", command=["t"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "nowhere" in err


def test_a_damaged_checkpoint_unit_is_refused_by_its_manifest(tmp_path: Path, capsys) -> None:
    """Any file of a checkpoint (state.json, resume.pkl, ...) that is not the one saved
    with the model is refused before anything is loaded."""
    pytest.importorskip("stable_baselines3")
    from hawkmoth_gym.training import main as train_main
    from hawkmoth_gym.training import save_pair

    model, vn = _tiny_model()
    ck = save_pair(
        model,
        vn,
        tmp_path / "checkpoints" / "step_0000000016",
        {"state.json": {"num_timesteps": 16, "stage": 0}, "resume.pkl": {"version": 1}},
    )
    (ck / "state.json").write_text('{"num_timesteps": 99}')
    assert train_main(SMOKE, tmp_path / "out", ck, command=["t"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "state.json" in err and "does not match" in err


def test_the_progress_log_is_continued_without_rows_past_the_checkpoint(tmp_path: Path) -> None:
    """--resume into the run directory: SB3's CSV writer truncated logs/progress.csv;
    now the rows up to the checkpoint stay, a row cut by the crash and rows of the lost
    attempt past the checkpoint go, and new rows (even with new columns) follow."""
    pytest.importorskip("stable_baselines3")
    import csv

    from hawkmoth_gym.checkpoint import _logger

    logs = tmp_path / "logs"
    logs.mkdir()
    (logs / "progress.csv").write_text(
        "time/total_timesteps,train/loss\n512,0.5\n1024,0.25\n1536,0.125\n2048,0.0"
    )  # the last row was cut (no newline): the attempt crashed while writing it
    lg = _logger(logs, ["csv"], append=True, start_step=1024)
    lg.record("time/total_timesteps", 1536)
    lg.record("train/loss", 0.2)
    lg.record("train/new_column", 7)
    lg.dump(1536)
    lg.close()
    with open(logs / "progress.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["time/total_timesteps"] for r in rows] == ["512", "1024", "1536"]
    assert [r["train/loss"] for r in rows] == ["0.5", "0.25", "0.2"]
    assert [r["train/new_column"] for r in rows] == ["", "", "7"]
    # a fresh --out starts a new log
    lg = _logger(logs, ["csv"], append=False, start_step=1024)
    lg.record("time/total_timesteps", 3)
    lg.dump(3)
    lg.close()
    assert (logs / "progress.csv").read_text() == "time/total_timesteps\n3\n"


@pytest.mark.parametrize("when", ["resume", "new_column"])
def test_an_interrupted_progress_log_rewrite_keeps_every_row(
    tmp_path: Path, monkeypatch, when: str
) -> None:
    """logs/progress.csv is only appended to or replaced whole: a KeyboardInterrupt
    while the kept rows are written on --resume, or while SB3 rewrites the file for a new
    column, leaves every earlier row (SB3's writer rewrote it in place: an interrupt
    there lost the log)."""
    pytest.importorskip("stable_baselines3")
    from hawkmoth_gym import atomic
    from hawkmoth_gym.checkpoint import _logger

    logs = tmp_path / "logs"
    logs.mkdir()
    before = "time/total_timesteps,train/loss\n512,0.5\n1024,0.25\n"
    (logs / "progress.csv").write_text(before)
    real = atomic.write_bytes

    def interrupted_write(path, data):
        with atomic.atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                fh.write(data[: len(data) // 2])
            raise KeyboardInterrupt("injected")
        return real(path, data)  # not reached

    if when == "resume":
        monkeypatch.setattr(atomic, "write_bytes", interrupted_write)
        with pytest.raises(KeyboardInterrupt):
            _logger(logs, ["csv"], append=True, start_step=1024)
    else:
        lg = _logger(logs, ["csv"], append=True, start_step=1024)
        lg.record("time/total_timesteps", 1536)
        lg.record("train/loss", 0.125)
        lg.dump(1536)  # appended: no new column
        before += "1536,0.125\n"
        assert (logs / "progress.csv").read_text() == before
        monkeypatch.setattr(atomic, "write_bytes", interrupted_write)
        lg.record("time/total_timesteps", 2048)
        lg.record("train/new_column", 7)
        with pytest.raises(KeyboardInterrupt):
            lg.dump(2048)
    monkeypatch.undo()
    assert (logs / "progress.csv").read_text() == before
    assert not [p for p in logs.iterdir() if ".tmp-" in p.name]
