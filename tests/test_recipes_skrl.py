"""The skrl recipe of docs/ecosystem.md, as an skrl user writes it: ``wrap_env`` on the
native vector env without a wrapper argument (hover and flower), then PPO with its default
configuration and the default ``SequentialTrainer`` (which calls ``env.call("render")``
every step) for a few hundred timesteps. Pinned in requirements/skrl.txt.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import pytest

import hawkmoth_gym  # noqa: F401  (registers the envs, as a user's script does)
from hawkmoth_gym import ENV_ID, FLOWER_ENV_ID

# skrl's default trainer renders every timestep; without a render mode each render warns,
# as Gymnasium's own envs do (the trainer's `headless=True` skips the calls)
pytestmark = [
    pytest.mark.recipes,
    pytest.mark.filterwarnings("ignore:.*render\\(\\) called without a render_mode"),
]
torch = pytest.importorskip("torch")
pytest.importorskip("skrl")
from skrl.envs.wrappers.torch import wrap_env  # noqa: E402
from skrl.envs.wrappers.torch.gymnasium_envs import GymnasiumWrapper  # noqa: E402
from skrl.models.torch import DeterministicMixin, GaussianMixin, Model  # noqa: E402

NUM_ENVS = 8
WINGBEATS = 5  # 10 control steps: the run crosses many autoresets


class Policy(GaussianMixin, Model):
    """A small Gaussian policy (skrl's mixin API)."""

    def __init__(self, observation_space, action_space, device) -> None:
        Model.__init__(
            self, observation_space=observation_space, action_space=action_space, device=device
        )
        GaussianMixin.__init__(self, clip_actions=True)
        self.net = torch.nn.Sequential(
            torch.nn.Linear(self.num_observations, 64),
            torch.nn.Tanh(),
            torch.nn.Linear(64, self.num_actions),
        )
        self.log_std = torch.nn.Parameter(torch.zeros(self.num_actions))

    def compute(self, inputs, role=""):
        return self.net(inputs["observations"]), {"log_std": self.log_std}


class Value(DeterministicMixin, Model):
    """A small state-value network."""

    def __init__(self, observation_space, action_space, device) -> None:
        Model.__init__(
            self, observation_space=observation_space, action_space=action_space, device=device
        )
        DeterministicMixin.__init__(self)
        self.net = torch.nn.Sequential(
            torch.nn.Linear(self.num_observations, 64), torch.nn.Tanh(), torch.nn.Linear(64, 1)
        )

    def compute(self, inputs, role=""):
        return self.net(inputs["observations"]), {}


@pytest.mark.parametrize("env_id", [ENV_ID, FLOWER_ENV_ID])
def test_wrap_env_recognises_the_native_vector_env(env_id: str) -> None:
    native = gym.make_vec(env_id, NUM_ENVS, max_wingbeats=WINGBEATS)
    env = wrap_env(native)  # wrapper="auto": skrl inspects the class's direct bases
    assert isinstance(env, GymnasiumWrapper) and env._vectorized
    assert env.num_envs == NUM_ENVS
    assert env.observation_space == native.single_observation_space
    assert env.action_space == native.single_action_space
    obs, _ = env.reset()
    assert obs.shape == (NUM_ENVS, native.single_observation_space.shape[0])
    actions = torch.zeros(NUM_ENVS, 7)
    obs, reward, terminated, truncated, _ = env.step(actions)
    assert obs.shape[0] == reward.shape[0] == terminated.shape[0] == truncated.shape[0]
    assert reward.shape == (NUM_ENVS, 1) and reward.dtype == torch.float32
    # skrl's render is the vector env's call("render"): one entry per env, as
    # SyncVectorEnv's (None each, without a render mode)
    sync = gym.make_vec(env_id, NUM_ENVS, vectorization_mode="sync", max_wingbeats=WINGBEATS)
    sync.reset(seed=0)
    assert env.render() == sync.call("render") == (None,) * NUM_ENVS
    sync.close()
    env.close()


def _train_ppo(env_id: str, tmp_path: Path, timesteps: int, **kwargs) -> tuple:
    from skrl.agents.torch.ppo import PPO, PPO_CFG
    from skrl.memories.torch import RandomMemory
    from skrl.trainers.torch import SequentialTrainer
    from skrl.utils import set_seed

    set_seed(0)
    env = wrap_env(gym.make_vec(env_id, NUM_ENVS, max_wingbeats=WINGBEATS, **kwargs))
    cfg = PPO_CFG()  # the defaults, but for where the TensorBoard files and checkpoints go
    cfg.experiment.directory = str(tmp_path)
    memory = RandomMemory(memory_size=cfg.rollouts, num_envs=env.num_envs, device=env.device)
    models = {
        "policy": Policy(env.observation_space, env.action_space, env.device),
        "value": Value(env.observation_space, env.action_space, env.device),
    }
    agent = PPO(
        models=models,
        memory=memory,
        observation_space=env.observation_space,
        action_space=env.action_space,
        device=env.device,
        cfg=cfg,
    )
    before = {k: [p.detach().clone() for p in m.parameters()] for k, m in models.items()}
    # the trainer's defaults, but closing the env here rather than from an atexit hook
    # (which would keep every test's env alive and log into pytest's closed capture)
    trainer_cfg = {"timesteps": timesteps, "close_environment_at_exit": False}
    SequentialTrainer(env=env, agents=agent, cfg=trainer_cfg).train()
    env.close()
    changed = {
        k: all(not torch.equal(a, b) for a, b in zip(before[k], m.parameters(), strict=True))
        for k, m in models.items()
    }
    finite = all(torch.isfinite(p).all() for m in models.values() for p in m.parameters())
    return memory, cfg, changed, finite


@pytest.mark.parametrize(
    ("env_id", "autoreset_mode"),
    [(ENV_ID, None), (ENV_ID, "SameStep"), (FLOWER_ENV_ID, None)],
    ids=["hover", "hover-same-step", "flower"],
)
def test_ppo_with_the_default_sequential_trainer(
    env_id: str, autoreset_mode: str | None, tmp_path: Path, one_torch_thread
) -> None:
    """Trains (the default trainer also calls ``env.call("render")`` at every timestep),
    and what skrl stored is what the env gave: under the default NEXT_STEP autoreset the
    step after each episode's end is Gymnasium's ignored reset step (reward 0, not done),
    which skrl stores as a transition; under SAME_STEP there is none."""
    kwargs = {} if autoreset_mode is None else {"autoreset_mode": autoreset_mode}
    timesteps = 320
    memory, cfg, changed, finite = _train_ppo(env_id, tmp_path, timesteps, **kwargs)
    # the last rollout: `rollouts` timesteps × NUM_ENVS
    rewards = memory.get_tensor_by_name("rewards").squeeze(-1)
    ended = memory.get_tensor_by_name("terminated") | memory.get_tensor_by_name("truncated")
    ended = ended.squeeze(-1)
    assert rewards.shape == ended.shape == (cfg.rollouts, NUM_ENVS)
    assert torch.isfinite(rewards).all() and ((rewards >= 0) & (rewards <= 1)).all()
    # at most 10 control steps per episode (11 timesteps with the ignored one)
    assert ended.sum() >= NUM_ENVS * (cfg.rollouts // (2 * WINGBEATS + 1))
    # a real step's bounded reward alive / (1 + cost) is > 0: 0 marks the ignored steps
    ignored = rewards == 0
    if autoreset_mode == "SameStep":
        assert not ignored.any()
    else:
        # exactly the steps right after an episode's end
        assert torch.equal(ignored[1:], ended[:-1]) and ignored.any()
    # one update per `rollouts` timesteps, which moved both networks
    assert timesteps // cfg.rollouts >= 2
    assert changed == {"policy": True, "value": True} and finite
    # skrl wrote its TensorBoard summaries and checkpoints
    assert list(tmp_path.rglob("events.out.tfevents.*"))
    assert list(tmp_path.rglob("*.pt"))
