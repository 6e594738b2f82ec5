"""Shared set-up of the Python test suite.

The tests import the installed package (pytest runs with ``--import-mode=importlib``, see
pyproject.toml), so helpers live here as fixtures rather than in an importable module.
"""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

# Rendering tests draw with matplotlib: never open a window (set before matplotlib loads).
os.environ.setdefault("MPLBACKEND", "Agg")

REPO_ROOT = Path(__file__).resolve().parents[1]


def _keep_the_source_tree_off_sys_path() -> None:
    """``python -m pytest`` puts the working directory on ``sys.path``; run from the repo
    root, the source package (which holds no compiled ``_core`` after a wheel install)
    would then shadow the installed one. An editable install (``make develop``) builds
    ``_core`` into the source tree, which is then the package under test: leave it."""
    package = REPO_ROOT / "hawkmoth_gym"
    if any(package.glob("_core*.so")) or any(package.glob("_core*.pyd")):
        return
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != REPO_ROOT]


_keep_the_source_tree_off_sys_path()

import numpy as np  # noqa: E402
import pytest  # noqa: E402

if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    # A shell without job control starts its background jobs with SIGINT ignored; Python then
    # installs no KeyboardInterrupt handler and every child inherits the ignore. The Ctrl-C
    # tests (and the children they start) need the usual disposition: a handler here is reset
    # to the default in exec'd children.
    signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture
def rng() -> np.random.Generator:
    """A fixed-seed generator for test actions."""
    return np.random.default_rng(20240611)


@pytest.fixture
def short_episodes() -> dict:
    """Env keywords for short, rough hover episodes: 3 wingbeats (6 control steps) under
    severe gusts, so that envs truncate or terminate often within a few dozen steps."""
    return {"max_wingbeats": 3, "gust": "severe"}


@pytest.fixture
def noisy_episodes(short_episodes) -> dict:
    """``short_episodes`` with every per-episode random draw and the sensor-noise stream in
    play: noise, latency and the mass, frequency and trim-stroke randomisation."""
    return {
        **short_episodes,
        "sensor_noise": 0.02,
        "latency_wingbeats": 0.5,
        "randomisation__mass_fraction": 0.2,
        "randomisation__frequency_fraction": 0.1,
        "randomisation__trim_stroke_mean_deg": 5.0,
    }


@pytest.fixture
def one_torch_thread():
    """Torch and the rayon pool share the two cores: give torch one thread."""
    torch = pytest.importorskip("torch")
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


@pytest.fixture(autouse=True)
def _close_figures():
    """Closes the matplotlib figures a test left open (render tests)."""
    yield
    import sys

    plt = sys.modules.get("matplotlib.pyplot")
    if plt is not None:
        plt.close("all")


# --- comparing vector envs step by step (test_autoreset.py, test_gym_vector_wrappers.py) ---


def _to_numpy(x):
    """Torch tensors (``NumpyToTorch``) as numpy arrays; everything else unchanged."""
    if type(x).__module__.startswith("torch"):
        return x.detach().cpu().numpy()
    return x


def assert_identical(a, b, path: str = "") -> None:
    """``a`` and ``b`` are the same bit for bit: same keys (infos and their ``_key`` masks),
    same types, dtypes and shapes, same bytes; ``None`` and object arrays element-wise."""
    a, b = _to_numpy(a), _to_numpy(b)
    if isinstance(a, dict):
        assert isinstance(b, dict), f"{path}: dict vs {type(b).__name__}"
        assert set(a) == set(b), f"{path}: keys differ: {sorted(set(a) ^ set(b))}"
        for key in a:
            assert_identical(a[key], b[key], f"{path}[{key!r}]")
    elif isinstance(a, (list, tuple)):
        assert isinstance(b, (list, tuple)) and len(a) == len(b), f"{path}: {a!r} vs {b!r}"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_identical(x, y, f"{path}[{i}]")
    elif a is None or b is None:
        assert a is None and b is None, f"{path}: {a!r} vs {b!r}"
    elif isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        assert isinstance(a, np.ndarray) and isinstance(b, np.ndarray), f"{path}: types"
        assert a.dtype == b.dtype, f"{path}: dtype {a.dtype} vs {b.dtype}"
        assert a.shape == b.shape, f"{path}: shape {a.shape} vs {b.shape}"
        if a.dtype == object:
            for i, (x, y) in enumerate(zip(a.ravel(), b.ravel(), strict=True)):
                assert_identical(x, y, f"{path}[{i}]")
        else:
            assert a.tobytes() == b.tobytes(), f"{path}: values differ\n{a}\n{b}"
    else:
        assert type(a) is type(b), f"{path}: {type(a).__name__} vs {type(b).__name__}"
        assert a == b or (a != a and b != b), f"{path}: {a!r} vs {b!r}"


def record_run(env, actions, seed, nan_in_reset_rows: bool = False, prepare=None) -> list:
    """Everything ``env`` (a vector env, maybe wrapped) returns when reset with ``seed`` and
    stepped with ``actions`` (steps × N × k): ``("reset", out)`` / ``("step", out)``
    entries, and ``("raised", exception type name)`` if a call raised (the run stops
    there). Under ``DISABLED`` autoreset the ended envs are reset through ``reset_mask``.
    With ``nan_in_reset_rows`` (``NEXT_STEP``) the rows of envs being reset get NaN
    actions, which must be ignored. ``prepare`` converts each action batch (e.g. to torch)."""
    import copy

    from gymnasium.vector import AutoresetMode

    mode = env.metadata["autoreset_mode"]
    record: list = []
    ended = np.zeros(env.num_envs, dtype=bool)
    try:
        # copies: some wrappers hand out arrays they later change in place
        record.append(("reset", copy.deepcopy(env.reset(seed=seed))))
        for a in actions:
            a = np.array(a)
            if nan_in_reset_rows and mode == AutoresetMode.NEXT_STEP:
                a[ended] = np.nan
            out = copy.deepcopy(env.step(prepare(a) if prepare else a))
            record.append(("step", out))
            ended = np.asarray(_to_numpy(out[2])) | np.asarray(_to_numpy(out[3]))
            if mode == AutoresetMode.DISABLED and ended.any():
                out = env.reset(options={"reset_mask": ended.copy()})
                record.append(("reset", copy.deepcopy(out)))
                ended[:] = False
    except Exception as e:
        record.append(("raised", type(e).__name__))
    return record


def run_in_lockstep(native, reference, actions, seed, **kwargs) -> dict:
    """Runs both vector envs as :func:`record_run` does and asserts identical records,
    call by call. Returns counts of what the run exercised."""
    got = record_run(native, actions, seed, **kwargs)
    want = record_run(reference, actions, seed, **kwargs)
    assert native.metadata["autoreset_mode"] == reference.metadata["autoreset_mode"]
    assert [e[0] for e in got] == [e[0] for e in want], (got[-1], want[-1])
    for t, (x, y) in enumerate(zip(got, want, strict=True)):
        assert_identical(x, y, f"call {t} ({y[0]})")
    counts = {"terminated": 0, "truncated": 0, "both": 0, "masked_resets": 0, "raised": 0}
    for kind, *rest in want:
        if kind == "step":
            terminated = np.asarray(_to_numpy(rest[0][2]))
            truncated = np.asarray(_to_numpy(rest[0][3]))
            counts["terminated"] += int(terminated.sum())
            counts["truncated"] += int(truncated.sum())
            counts["both"] += int((terminated & truncated).sum())
        counts["masked_resets"] += kind == "reset"
        counts["raised"] += kind == "raised"
    counts["masked_resets"] -= 1  # the first reset
    return counts


def step_against_singles(vec, singles, seed, actions, info_keys=()) -> dict:
    """Steps a native vector env (``same_step`` autoreset) and one single env per slot (slot i
    seeded ``seed + i``, reset again where its episode ends) with the same actions, asserting
    bit-for-bit equal observations, rewards and flags, and equal ``info_keys`` (from
    ``final_info``, beside ``final_obs``, where an episode ended). Returns how many episodes
    terminated and truncated."""
    obs, _ = vec.reset(seed=seed)
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(obs[i], env.reset(seed=seed + i)[0])
    ends = {"terminated": 0, "truncated": 0}
    for step_actions in actions:
        obs, reward, terminated, truncated, info = vec.step(step_actions)
        for i, env in enumerate(singles):
            o, r, te, tr, inf = env.step(step_actions[i])
            assert reward[i] == r
            assert (terminated[i], truncated[i]) == (te, tr)
            if te or tr:
                ends["terminated"] += int(te)
                ends["truncated"] += int(tr)
                if info_keys:
                    np.testing.assert_array_equal(info["final_obs"][i], o)
                for key in info_keys:
                    assert np.all(info["final_info"][key][i] == inf[key]), key
                o, _ = env.reset()
            else:
                for key in info_keys:
                    assert np.all(info[key][i] == inf[key]), key
            np.testing.assert_array_equal(obs[i], o)
    return ends


@pytest.fixture
def against_singles():
    """:func:`step_against_singles` (tests cannot import conftest)."""
    return step_against_singles


def training_tensors(model_zip: Path) -> dict:
    """A saved SB3 model's policy parameters and Adam state by name (``policy.*``,
    ``adam.<group>.*``)."""
    from stable_baselines3 import PPO

    m = PPO.load(str(model_zip), device="cpu")
    out = {f"policy.{k}": v for k, v in m.policy.state_dict().items()}
    for i, group in enumerate(m.policy.optimizer.state_dict()["state"].values()):
        for k, v in group.items():
            out[f"adam.{i}.{k}"] = v
    return out


def assert_same_training_run(a: Path, b: Path) -> None:
    """Two training run directories hold the same result bit for bit: policy parameters,
    optimiser state and the observation/return normaliser statistics (mean, variance,
    sample count)."""
    import pickle

    import numpy as np
    import torch

    ta, tb = training_tensors(a / "model.zip"), training_tensors(b / "model.zip")
    assert ta.keys() == tb.keys()
    for k in ta:
        assert torch.equal(ta[k], tb[k]), f"{k} differs"
    va = pickle.loads((a / "vecnormalize.pkl").read_bytes())
    vb = pickle.loads((b / "vecnormalize.pkl").read_bytes())
    for attr in ("obs_rms", "ret_rms"):
        np.testing.assert_array_equal(getattr(va, attr).mean, getattr(vb, attr).mean)
        np.testing.assert_array_equal(getattr(va, attr).var, getattr(vb, attr).var)
        assert getattr(va, attr).count == getattr(vb, attr).count


@pytest.fixture
def same_training_run():
    """:func:`assert_same_training_run` (tests cannot import conftest)."""
    return assert_same_training_run


@pytest.fixture
def model_tensors():
    """:func:`training_tensors` (tests cannot import conftest)."""
    return training_tensors


@pytest.fixture
def identical():
    """:func:`assert_identical` (tests cannot import conftest)."""
    return assert_identical


@pytest.fixture
def lockstep():
    """:func:`run_in_lockstep` (tests cannot import conftest)."""
    return run_in_lockstep


@pytest.fixture
def recorded():
    """:func:`record_run` (tests cannot import conftest)."""
    return record_run


@pytest.fixture(scope="session")
def ray_cluster():
    """A private loopback Ray cluster (``ray.cluster_utils.Cluster``) for the tests marked
    ``ray``, this process connected to it: a head node with 2 CPUs, every process on
    127.0.0.1, no dashboard, a small object store, a short temp dir (Ray's socket paths must
    stay under 108 bytes, which pytest's tmp paths exceed) removed afterwards. Tests add
    worker nodes (``hawkmoth_gym.scale.cluster.add_loopback_node``) and remove them. Skips
    when Ray is not installed (``pip install -r requirements/ray.txt``)."""
    import shutil
    import tempfile

    ray = pytest.importorskip("ray")
    from hawkmoth_gym.scale.cluster import loopback_cluster

    temp_dir = tempfile.mkdtemp(prefix="hmray", dir="/tmp")
    saved = {k: os.environ.get(k) for k in ("RAY_TMPDIR", "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER")}
    cluster = loopback_cluster(temp_dir, num_cpus=2)
    try:
        yield cluster
    finally:
        ray.shutdown()
        cluster.shutdown()
        shutil.rmtree(temp_dir, ignore_errors=True)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@pytest.fixture(scope="session")
def ray_local(ray_cluster):
    """``ray``, connected to :func:`ray_cluster` (a command given ``--address local`` uses
    that Ray and leaves it running)."""
    import ray

    return ray


# --- test tiers ---------------------------------------------------------------------------

#: Test files of the whole suite only (`make test`), marked ``full``: the everyday tier
#: (`make test-fast`, ``pytest -m "not full"``) leaves them out. Each trains a policy, runs
#: the whole report, a grid or sweep of analyses, a Ray cluster or a wheel install.
FULL_TIER_FILES = frozenset(
    {
        "test_report.py",
        "test_sweep.py",
        "test_grid.py",
        "test_wheel.py",
    }
)
#: File name prefixes of the same tier (training runs, third-party recipes, Ray).
FULL_TIER_PREFIXES = ("test_training", "test_recipes", "test_ray")
#: Markers whose tests are of the same tier wherever they are.
FULL_TIER_MARKERS = ("wheel", "recipes", "ray")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Marks the tests of the whole suite only ``full`` (see :data:`FULL_TIER_FILES`)."""
    for item in items:
        name = item.path.name
        if (
            name in FULL_TIER_FILES
            or name.startswith(FULL_TIER_PREFIXES)
            or any(item.get_closest_marker(m) is not None for m in FULL_TIER_MARKERS)
        ):
            item.add_marker(pytest.mark.full)
