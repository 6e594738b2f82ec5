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
