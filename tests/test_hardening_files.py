"""Files read back are validated before use: flower trajectory files bounded from their
headers (hawkmoth_gym/trajectory.py), checkpoint documents and normalisers checked
(hawkmoth_gym/checkpoint.py), each failure a typed error naming the file."""

from __future__ import annotations

import io
import os
import pickle
import zipfile
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hawkmoth_gym import ConfigError, HawkmothError
from hawkmoth_gym.atomic import CorruptFileError
from hawkmoth_gym.trajectory import MAX_SAMPLES, load_trajectory, resolve_trajectory_file

FIELD = "flower.trajectory_file"


def _npy_header_only(path: Path, shape: tuple, dtype: str = "<f8") -> None:
    """An .npy file whose header promises ``shape`` with almost no data behind it."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buf, {"descr": dtype, "fortran_order": False, "shape": shape}
    )
    path.write_bytes(b"\x93NUMPY\x01\x00" + buf.getvalue()[8:] + b"\0" * 64)


def test_a_huge_npy_shape_header_is_refused_from_the_header(tmp_path: Path) -> None:
    """A 2.3 MB file of 300 M samples took 26 s and 5.5 GB before the cap was checked; a
    header of 10**15 rows is refused at once, without reading the data."""
    p = tmp_path / "huge.npy"
    _npy_header_only(p, (10**15, 2))
    with pytest.raises(ConfigError, match="at most") as info:
        load_trajectory(p)
    assert info.value.field == FIELD
    _npy_header_only(p, (1000, 2))  # a header that promises more than there is
    with pytest.raises(ConfigError, match="truncated"):
        load_trajectory(p)


def test_a_huge_npz_member_is_refused_from_its_header(tmp_path: Path) -> None:
    p = tmp_path / "huge.npz"
    member = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        member, {"descr": "<f8", "fortran_order": False, "shape": (300_000_000,)}
    )
    with zipfile.ZipFile(p, "w") as zf:
        zf.writestr("times_s.npy", member.getvalue())
        zf.writestr("positions_r.npy", member.getvalue())
    with pytest.raises(ConfigError, match="at most") as info:
        load_trajectory(p)
    assert info.value.field == FIELD


@pytest.mark.parametrize(
    "content",
    [b"", b"PK\x03\x04garbage", b"not a zip at all", b"\x93NUMPY\x09\x00"],
    ids=["empty", "bad-zip", "text", "bad-npy-version"],
)
@pytest.mark.parametrize("suffix", [".npz", ".npy"])
def test_a_bad_numpy_file_is_a_config_error(tmp_path: Path, content, suffix) -> None:
    p = tmp_path / f"bad{suffix}"
    p.write_bytes(content)
    with pytest.raises(ConfigError) as info:
        load_trajectory(p)
    assert info.value.field == FIELD


def test_complex_object_and_bool_arrays_are_refused(tmp_path: Path) -> None:
    t = np.linspace(0, 1, 5)
    for dtype in (np.complex128, np.bool_):
        p = tmp_path / f"x_{np.dtype(dtype).name}.npz"
        np.savez(p, times_s=t.astype(dtype), positions_r=t.astype(dtype))
        with pytest.raises(ConfigError, match="real numbers"):
            load_trajectory(p)
    p = tmp_path / "obj.npy"
    np.save(p, np.array([[0, 0], [1, "a"]], dtype=object), allow_pickle=True)
    with pytest.raises(ConfigError, match=r"real numbers|not a numpy"):
        load_trajectory(p)


def test_what_is_not_a_regular_file_is_named_as_such(tmp_path: Path) -> None:
    fifo = tmp_path / "t.csv"
    os.mkfifo(fifo)
    for path, what in ((fifo, "FIFO"), (tmp_path, "directory"), (os.devnull, "device")):
        with pytest.raises(ConfigError, match=what) as info:
            load_trajectory(path)
        assert info.value.field == FIELD


def test_the_csv_is_strict_and_never_quotes_the_file(tmp_path: Path) -> None:
    secret = tmp_path / "secret.txt"
    secret.write_text("time,position\n0,0\nroot:SECRET-LINE\n")
    link = tmp_path / "t.csv"
    link.symlink_to(secret)
    with pytest.raises(ConfigError) as info:
        load_trajectory(link)
    assert "SECRET" not in str(info.value) and ":3" in str(info.value)
    p = tmp_path / "u.csv"
    p.write_text("0,0\n1_0,1\n")  # float() reads 1_0 as 10
    with pytest.raises(ConfigError, match="decimal"):
        load_trajectory(p)


def test_a_byte_order_mark_keeps_the_first_sample(tmp_path: Path) -> None:
    p = tmp_path / "bom.csv"
    p.write_bytes("\ufeff0,0.5\n1,0.25\n2,0\n".encode())
    section = load_trajectory(p)
    assert section["times_s"] == [0.0, 1.0, 2.0]
    assert section["positions_r"] == [0.5, 0.25, 0.0]


def test_a_trajectory_file_beside_another_signal_is_refused(tmp_path: Path) -> None:
    p = tmp_path / "t.csv"
    p.write_text("0,0\n1,0.5\n")
    with pytest.raises(ConfigError) as info:
        resolve_trajectory_file({"signal": "sine", "trajectory_file": str(p)})
    assert info.value.field == "flower.signal"
    flower = {"trajectory_file": str(p)}
    resolve_trajectory_file(flower)
    assert flower["signal"] == "samples" and flower["times_s"] == [0.0, 1.0]


def test_the_loader_is_reexported_from_the_flower_module() -> None:
    from hawkmoth_gym import flower, trajectory

    assert flower.load_trajectory is trajectory.load_trajectory
    assert flower.MAX_SAMPLES == MAX_SAMPLES


@settings(
    max_examples=60,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    data=st.binary(min_size=0, max_size=400),
    suffix=st.sampled_from([".csv", ".npy", ".npz", ".txt"]),
    keep_header=st.booleans(),
)
def test_any_trajectory_file_loads_or_is_a_config_error(
    tmp_path: Path, data: bytes, suffix: str, keep_header: bool
) -> None:
    """Random bytes (after a valid file's first bytes, or alone) under each suffix: a
    valid section or a ConfigError naming a flower field, never another exception."""
    p = tmp_path / f"t{suffix}"
    if keep_header:
        good = io.BytesIO()
        if suffix == ".npz":
            np.savez(good, times_s=np.arange(3.0), positions_r=np.zeros(3))
        elif suffix == ".npy":
            np.save(good, np.zeros((3, 2)))
        else:
            good.write(b"time,position\n0,0\n")
        data = good.getvalue()[: len(good.getvalue()) // 2] + data
    p.write_bytes(data)
    try:
        section = load_trajectory(p)
    except ConfigError as err:
        assert err.field is not None and err.field.startswith("flower.")
    else:
        assert section["signal"] == "samples" and len(section["times_s"]) >= 2


# --------------------------------------------------------------------------------------
# checkpoint documents and normalisers


def _rms(shape):
    return SimpleNamespace(mean=np.zeros(shape), var=np.ones(shape), count=10.0)


class FakeNormalizer:
    """The attributes of an SB3 VecNormalize that the checks read."""

    def __init__(self, obs_shape=(23,)) -> None:
        self.obs_rms, self.ret_rms = _rms(obs_shape), _rms(())
        self.norm_obs, self.norm_reward = True, True
        self.clip_obs, self.clip_reward, self.epsilon, self.gamma = 10.0, 10.0, 1e-8, 0.99

    def normalize_obs(self, obs):  # pragma: no cover - not called
        return obs


@pytest.mark.parametrize(
    "corrupt, needle",
    [
        (lambda v: v.obs_rms.mean.__setitem__(0, np.nan), "non-finite"),
        (lambda v: setattr(v.obs_rms, "mean", np.zeros(5)), "differ"),
        (lambda v: setattr(v, "obs_rms", _rms((5,))), "shape"),
        (lambda v: setattr(v.obs_rms, "var", -np.ones(23)), "negative"),
        (lambda v: setattr(v.obs_rms, "count", 0.0), "count"),
        (lambda v: setattr(v.ret_rms, "var", np.nan), "non-finite"),
        (lambda v: setattr(v, "clip_obs", float("inf")), "clip_obs"),
        (lambda v: setattr(v, "gamma", 3.0), "gamma"),
        (lambda v: setattr(v.obs_rms, "mean", "abc"), "numeric"),
    ],
    ids=[
        "nan-mean",
        "mean-var",
        "wrong-shape",
        "neg-var",
        "zero-count",
        "nan-ret",
        "inf-clip",
        "gamma",
        "str",
    ],
)
def test_a_corrupt_normaliser_is_a_corrupt_file_error(tmp_path: Path, corrupt, needle) -> None:
    from hawkmoth_gym.checkpoint import read_normalizer

    p = tmp_path / "vecnormalize.pkl"
    good = FakeNormalizer()
    p.write_bytes(pickle.dumps(good))
    assert read_normalizer(p, (23,)).gamma == 0.99
    bad = FakeNormalizer()
    corrupt(bad)
    p.write_bytes(pickle.dumps(bad))
    with pytest.raises(CorruptFileError, match=needle) as info:
        read_normalizer(p, (23,))
    assert info.value.path == p


@pytest.mark.parametrize(
    "name, text",
    [
        ("state.json", "[]"),
        ("state.json", '{"num_timesteps": -1}'),
        ("state.json", '{"num_timesteps": true}'),
        ("state.json", '{"num_timesteps": 5, "stage": "x"}'),
        ("state.json", "{"),
        ("training_log.json", "[1, 2]"),
        ("training_log.json", '{"rollouts": 3}'),
        ("training_log.json", '{"best": [1]}'),
        ("training_log.json", "\xff"),
    ],
)
def test_corrupt_checkpoint_documents_are_corrupt_file_errors(tmp_path: Path, name, text) -> None:
    from hawkmoth_gym.checkpoint import read_state, read_training_log

    p = tmp_path / name
    p.write_bytes(text.encode("latin-1"))
    reader = read_state if name == "state.json" else read_training_log
    with pytest.raises(CorruptFileError) as info:
        reader(p)
    assert info.value.path == p and isinstance(info.value, HawkmothError)


@pytest.mark.parametrize(
    "payload",
    [
        b"garbage",
        pickle.dumps([1, 2]),
        pickle.dumps({"env": {}, "version": 99}),
        pickle.dumps({"env": {}, "version": 1, "num_timesteps": "x"}),
        pickle.dumps({"env": {}, "version": 1, "num_timesteps": 4, "rng": {}}),
        # a pickle whose reconstruction raises an arbitrary error
        b"cbuiltins\nint\n(S'x'\ntR.",
    ],
)
def test_a_corrupt_resume_state_is_a_corrupt_file_error(tmp_path: Path, payload) -> None:
    from hawkmoth_gym.checkpoint import read_resume_state

    p = tmp_path / "resume.pkl"
    p.write_bytes(payload)
    with pytest.raises(CorruptFileError) as info:
        read_resume_state(p)
    assert info.value.path == p


def test_a_model_zip_with_a_garbage_member_is_a_corrupt_file_error(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    from hawkmoth_gym.checkpoint import load_model

    p = tmp_path / "model.zip"
    with zipfile.ZipFile(p, "w") as zf:
        zf.writestr("data", "{not json")
        zf.writestr("policy.pth", b"\x00garbage")
        zf.writestr("pytorch_variables.pth", b"junk")
    with pytest.raises(CorruptFileError) as info:
        load_model(p)
    assert info.value.path == p


# --------------------------------------------------------------------------------------
# train --resume on a corrupt checkpoint: one line, exit 2, nothing committed

SMOKE = Path(__file__).resolve().parents[1] / "hawkmoth_gym" / "data" / "configs" / "smoke.toml"


def _tiny_checkpoint(tmp_path: Path, corrupt_normaliser=None) -> Path:
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from hawkmoth_gym.sb3 import make_sb3_vec_env
    from hawkmoth_gym.training import save_pair

    vn = VecNormalize(make_sb3_vec_env(2, seed=0, max_wingbeats=4.0))
    model = PPO("MlpPolicy", vn, n_steps=8, batch_size=16, seed=0, device="cpu")
    if corrupt_normaliser is not None:
        corrupt_normaliser(vn)
    return save_pair(model, vn, tmp_path / "checkpoints" / "step_0000000016")


@pytest.mark.parametrize(
    "corrupt",
    [
        lambda vn: vn.obs_rms.mean.__setitem__(0, np.nan),
        lambda vn: setattr(vn.obs_rms, "mean", np.zeros(5)),
    ],
    ids=["nan-mean", "wrong-shape"],
)
def test_resume_refuses_a_corrupt_normaliser_with_one_line_and_exit_2(
    tmp_path: Path, capsys, corrupt
) -> None:
    """`train --resume` accepted a normaliser with a NaN mean or a mean of the wrong
    shape, exited 0 and committed it as the run's final model."""
    pytest.importorskip("stable_baselines3")
    from hawkmoth_gym.training import main as train_main

    ck = _tiny_checkpoint(tmp_path, corrupt)
    out = tmp_path / "out"
    assert train_main(SMOKE, out, ck, command=["t"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "CorruptFileError" in err and "vecnormalize.pkl" in err
    assert not (out / "model.zip").exists()


def test_a_journal_naming_a_file_outside_the_checkpoint_never_writes_there(
    tmp_path: Path, capsys
) -> None:
    """A pair.json.pending naming ../../../victim.txt made recovery write there, exit 0."""
    pytest.importorskip("stable_baselines3")
    import hashlib
    import json

    from hawkmoth_gym.atomic import PENDING
    from hawkmoth_gym.controllers import PPOController
    from hawkmoth_gym.training import main as train_main

    ck = _tiny_checkpoint(tmp_path)
    (ck / ".model.zip.tmp-evil").write_bytes(b"evil")
    digest = hashlib.sha256(b"evil").hexdigest()
    victim = "../../../victim.txt"
    journal = {"files": {victim: {"tmp": ".model.zip.tmp-evil", "sha256": digest}}}
    (ck / PENDING).write_text(json.dumps(journal))
    assert train_main(SMOKE, tmp_path / "out", ck, command=["t"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "outside its folder" in err
    with pytest.raises(CorruptFileError, match="outside its folder"):
        PPOController.load(ck / "model.zip")
    assert not (ck / victim).resolve().exists()


def test_evaluating_a_policy_of_another_observation_space_is_a_policy_mismatch() -> None:
    """`evaluate` with a flower policy (26 observations) on the hover envs (23) crashed
    with a traceback; tracking refused the same with PolicyMismatchError."""
    from gymnasium.spaces import Box

    from hawkmoth_gym.analyses.tracking import PolicyMismatchError
    from hawkmoth_gym.evaluate import Scenario, run_scenarios

    class FlowerPolicy:
        model = SimpleNamespace(observation_space=Box(-1, 1, (26,)), action_space=Box(-1, 1, (7,)))

        def act(self, obs):  # pragma: no cover - never reached
            raise AssertionError("ran an episode")

    with pytest.raises(PolicyMismatchError, match=r"\(26,\)") as info:
        run_scenarios(FlowerPolicy(), [Scenario("calm", "none", 0, None)], max_wingbeats=1.0)
    assert info.value.field == "controller" and isinstance(info.value, HawkmothError)
