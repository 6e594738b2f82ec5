"""The public API as a user's type checker sees it (checked by mypy in ``make lint``, never
run): the types of what the extension, the environments and the stages return, and that
the binding classes cannot be subclassed. A wrong stub or annotation fails here as an
``assert_type`` mismatch; ``warn_unused_ignores`` makes each ``type: ignore`` below a
check that the checker does reject that line."""

from __future__ import annotations

from pathlib import Path
from typing import Any, assert_type

import numpy as np
import numpy.typing as npt

from hawkmoth_gym import ConfigError, HawkmothError, _core, report
from hawkmoth_gym.env import HawkmothHoverEnv
from hawkmoth_gym.stages import STAGES, Stage, damping, evaluate, floquet, trim
from hawkmoth_gym.vector import HawkmothVectorEnv


def the_extension() -> None:
    sim = _core.Simulator()
    assert_type(sim, _core.Simulator)
    assert_type(sim.state, npt.NDArray[np.float64])
    assert_type(sim.time, float)
    assert_type(sim.steps_per_wingbeat, int)
    assert_type(sim.units(), dict[str, float])
    assert_type(sim.diagnostics(), dict[str, Any])
    sim.state = np.zeros(_core.STATE_LEN, dtype=np.float32)  # float32 is accepted
    sim.step(3)
    assert_type(_core.trim(), dict[str, Any])

    batch = _core.BatchEnv([_core.BatchEnv.default_config()], [0], threads=1)
    obs = batch.reset()
    assert_type(obs, npt.NDArray[np.float32])
    obs, reward, terminated, truncated, info = batch.step(np.zeros((1, batch.action_dim)))
    assert_type(reward, npt.NDArray[np.float64])
    assert_type(terminated, npt.NDArray[np.bool_])
    assert_type(truncated, npt.NDArray[np.bool_])
    assert_type(info, dict[str, Any])
    assert_type(_core.BatchEnv.reward_term_names(), list[str])

    err = ConfigError("x")
    assert_type(err.field, str | None)
    assert issubclass(ConfigError, HawkmothError)


# a #[pyclass] without `subclass` is final
class _NotASimulator(_core.Simulator):  # type: ignore[misc]
    pass


class _NotABatch(_core.BatchEnv):  # type: ignore[misc]
    pass


def the_environments() -> None:
    env = HawkmothHoverEnv(gust="light")
    env.reset(seed=0)
    venv = HawkmothVectorEnv(num_envs=2)
    assert_type(venv.num_envs, int)


def the_stages() -> None:
    for stage in STAGES:
        assert_type(stage, Stage)
    r = trim.run(trim.Config(kinematics="sinusoidal"))
    assert_type(r, trim.Result)
    assert_type(r.documents(), dict[str, str])
    assert_type(r.plot(Path("figures")), list[Path])
    assert_type(r.markdown(Path(".")), list[str])
    assert_type(r.exit_code(), int)
    d = damping.run(damping.Config(wingbeats=10, figures=False))
    assert_type(d.data, dict[str, Any])
    f = floquet.run(floquet.Config(progress=False), {"modes": None})
    assert_type(f.model.A, np.ndarray)
    e = evaluate.run(evaluate.Config(controller="lqr", episodes_per_level=1))
    assert_type(e.evaluation.controller, str)
    trim.Config(kinematics=3)  # type: ignore[arg-type]
    assert_type(report.main(Path("results"), quick=True), int)
