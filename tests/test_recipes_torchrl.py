"""The TorchRL recipes of docs/ecosystem.md, as a TorchRL user writes them: ``GymEnv`` by id
(``check_env_specs``, a seeded rollout equal to the plain env's), ``GymWrapper`` over the
native vector env with ``autoreset_mode="Disabled"`` (TorchRL's partial resets through
``reset_mask``) and with ``"SameStep"``, the infos read into the tensordict, and a short
``Collector`` + ``ClipPPOLoss`` training loop. Pinned in requirements/torchrl.txt.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import hawkmoth_gym  # noqa: F401  (registers the envs, as a user's script does)
from hawkmoth_gym import ENV_ID, FLOWER_ENV_ID, ConfigError

pytestmark = pytest.mark.recipes
torch = pytest.importorskip("torch")
torchrl_envs = pytest.importorskip("torchrl.envs")
from torchrl.envs.utils import check_env_specs  # noqa: E402

GymEnv, GymWrapper = torchrl_envs.GymEnv, torchrl_envs.GymWrapper

# 5 wingbeats = 10 control steps: short episodes, so every run below crosses many resets
WINGBEATS = 5
STEPS_PER_EPISODE = 2 * WINGBEATS


def _reward_from_terms(reward_config: dict, terms: dict[str, np.ndarray]) -> np.ndarray:
    """The bounded reward ``alive / (1 + Σ w·term)`` (docs/tasks.md) from the info's terms."""
    cost = sum(reward_config[name] * np.asarray(value) for name, value in terms.items())
    return reward_config["alive"] / (1.0 + np.maximum(cost, 0.0))


def test_an_unknown_keyword_is_the_type_error_gym_env_falls_back_on() -> None:
    """``GymEnv`` passes ``frameskip=1`` and drops it only on this TypeError's wording."""
    with pytest.raises(TypeError, match="unexpected keyword argument 'frameskip'") as e:
        gym.make(ENV_ID, frameskip=1)
    assert isinstance(e.value, ConfigError)


@pytest.mark.parametrize("env_id", [ENV_ID, FLOWER_ENV_ID])
def test_gym_env_by_id_passes_check_env_specs(env_id: str) -> None:
    env = GymEnv(env_id, max_wingbeats=WINGBEATS)
    assert env.batch_size == torch.Size([])
    assert env.observation_spec["observation"].shape == gym.make(env_id).observation_space.shape
    assert env.action_spec.shape == (7,)
    check_env_specs(env)
    td = env.rollout(3 * STEPS_PER_EPISODE, break_when_any_done=False)
    assert td.batch_size == torch.Size([3 * STEPS_PER_EPISODE])
    assert torch.isfinite(td["next", "observation"]).all()
    # the bounded reward lies in (0, 1]
    reward = td["next", "reward"]
    assert ((reward > 0) & (reward <= 1)).all()
    # the time limit truncates every episode at the latest after STEPS_PER_EPISODE steps
    assert td["next", "done"].sum() >= 3
    env.close()


def test_gym_env_rollout_equals_the_plain_env() -> None:
    """Seeded with ``set_seed``, TorchRL's rollout is the plain env's episode: ``set_seed``
    resets with the seed, the rollout resets once more (the seeded stream continues)."""
    kwargs = {"max_wingbeats": WINGBEATS, "gust": "severe"}
    actions = torch.rand(STEPS_PER_EPISODE - 1, 7, generator=torch.Generator().manual_seed(1))
    actions = 2 * actions - 1
    env = GymEnv(ENV_ID, **kwargs)
    env.set_seed(7)
    queue = iter(actions)

    def fixed_actions(td):
        td["action"] = next(queue)
        return td

    td = env.rollout(len(actions), policy=fixed_actions, break_when_any_done=False)
    plain = gym.make(ENV_ID, **kwargs)
    plain.reset(seed=7)
    obs, _ = plain.reset()
    np.testing.assert_array_equal(td["observation"][0].numpy(), obs)
    for t, a in enumerate(actions):
        obs, reward, terminated, truncated, _ = plain.step(a.numpy())
        np.testing.assert_array_equal(td["next", "observation"][t].numpy(), obs)
        # TorchRL stores the reward as float32: equal to the float64 one rounded
        assert td["next", "reward"][t].item() == np.float32(reward)
        assert td["next", "terminated"][t].item() == terminated
        assert td["next", "truncated"][t].item() == truncated
    env.close()


def test_gym_env_from_pixels_renders_the_moth() -> None:
    env = GymEnv(ENV_ID, from_pixels=True, pixels_only=False, max_wingbeats=WINGBEATS)
    td = env.rollout(2)
    pixels = td["pixels"]
    assert pixels.dtype == torch.uint8 and pixels.shape[0] == 2 and pixels.shape[-1] == 3
    assert pixels.shape[1] >= 64 and pixels.shape[2] >= 64
    assert pixels.float().std() > 0  # not a blank frame
    env.close()


def _vector(num_envs: int, mode: str, **kwargs) -> gym.vector.VectorEnv:
    return gym.make_vec(
        ENV_ID,
        num_envs,
        autoreset_mode=mode,
        max_wingbeats=WINGBEATS,
        gust="severe",
        **kwargs,
    )


def test_gym_wrapper_refuses_the_default_next_step_autoreset() -> None:
    """TorchRL takes SAME_STEP or DISABLED only: the setting the recipe needs."""
    with pytest.raises(RuntimeError, match="auto-reset mode must be one of SAME_STEP or DISABLED"):
        GymWrapper(gym.make_vec(ENV_ID, 2))


def _assert_resets_where_done(td, steps: int) -> tuple[int, np.ndarray]:
    """Between consecutive steps the observation carries over, except where the episode
    ended: there TorchRL reset the env (``reset_mask``) and the new episode starts. No
    episode outlives the time limit. Returns the number of episode ends and, per env and
    step, the steps since the last reset (or since the start of ``td``)."""
    done = td["next", "done"].squeeze(-1)
    carried = (td["next", "observation"][:, :-1] == td["observation"][:, 1:]).all(-1)
    assert torch.equal(carried, ~done[:, :-1])
    since_reset = np.zeros(done.shape, dtype=np.int64)
    count = np.zeros(done.shape[0], dtype=np.int64)
    for t in range(steps):
        count += 1
        since_reset[:, t] = count
        count[done[:, t].numpy()] = 0
    assert since_reset.max() <= STEPS_PER_EPISODE
    return int(done.sum()), since_reset


def test_gym_wrapper_over_the_native_vector_env_resets_partially() -> None:
    n, steps = 4, 4 * STEPS_PER_EPISODE
    env = GymWrapper(_vector(n, "Disabled"))
    assert env.batch_size == torch.Size([n])
    check_env_specs(env)
    td = env.rollout(steps, break_when_any_done=False)
    assert td.batch_size == torch.Size([n, steps])
    ends, _ = _assert_resets_where_done(td, steps)
    assert ends >= n * 3
    env.close()


@pytest.mark.parametrize("mode", ["Disabled", "SameStep"])
def test_gym_wrapper_reads_the_flat_infos(mode: str) -> None:
    """With ``info="flat"`` TorchRL's info reader (registered by hand under DISABLED, by
    ``GymWrapper`` itself under SAME_STEP) puts every info entry in the tensordict, one
    column per reward term, row for row with the reward."""
    n, steps = 3, 3 * STEPS_PER_EPISODE
    native = _vector(n, mode, info="flat")
    reward_config = native.config["reward"]
    env = GymWrapper(native)
    if mode == "Disabled":
        env.auto_register_info_dict()
    check_env_specs(env)
    td = env.rollout(steps, break_when_any_done=False)
    names = native.reward_term_names
    terms = {name: td["next", f"reward_terms/{name}"].numpy() for name in names}
    for key in ("tilt_deg", "position_error_r", "wingbeats", "diverged"):
        assert td["next", key].shape == (n, steps)
    # float32 rewards against the float64 formula: a few float32 ulps
    np.testing.assert_allclose(
        td["next", "reward"].squeeze(-1).numpy(),
        _reward_from_terms(reward_config, terms),
        rtol=1e-6,
    )
    # the episode clock: half a wingbeat per control step since the (partial) reset
    ends, since_reset = _assert_resets_where_done(td, steps)
    assert ends >= n * 2
    np.testing.assert_allclose(td["next", "wingbeats"].numpy(), 0.5 * since_reset, rtol=1e-12)
    env.close()


def test_gym_wrapper_under_same_step_takes_the_last_observation_from_final_obs() -> None:
    """Under SAME_STEP TorchRL's step holds the ended episode's last observation (from
    ``info["final_obs"]``) and the next step starts from the reset one: compared with the
    native env stepped directly with the same actions. Without gusts the env is
    deterministic, so the reference needs no shared seed."""
    n, steps = 2, 10
    kwargs = {"autoreset_mode": "SameStep", "max_wingbeats": 2, "gust": "none", "info": "flat"}
    actions = 2 * torch.rand(steps, n, 7, generator=torch.Generator().manual_seed(2)) - 1
    env = GymWrapper(gym.make_vec(ENV_ID, n, **kwargs))
    queue = iter(actions)

    def fixed_actions(td):
        td["action"] = next(queue)
        return td

    td = env.rollout(steps, policy=fixed_actions, break_when_any_done=False)
    reference = gym.make_vec(ENV_ID, n, **kwargs)
    obs, _ = reference.reset(seed=0)
    ends = 0
    for t, a in enumerate(actions):
        np.testing.assert_array_equal(td["observation"][:, t].numpy(), obs)
        obs, reward, terminated, truncated, info = reference.step(a.numpy())
        done = terminated | truncated
        last = np.stack([info["final_obs"][i] if done[i] else obs[i] for i in range(n)])
        np.testing.assert_array_equal(td["next", "observation"][:, t].numpy(), last)
        np.testing.assert_array_equal(td["next", "done"][:, t, 0].numpy(), done)
        np.testing.assert_array_equal(td["next", "reward"][:, t, 0].numpy(), reward.astype("f4"))
        ends += int(done.sum())
    assert ends >= n * 2  # 4 control steps per episode: two episodes ended in each env
    env.close()


def _ppo_modules(env):
    from tensordict.nn import NormalParamExtractor, TensorDictModule
    from torch import nn
    from torchrl.modules import ProbabilisticActor, TanhNormal, ValueOperator

    n_obs = env.observation_spec["observation"].shape[-1]
    n_act = env.action_spec.shape[-1]
    body = nn.Sequential(
        nn.Linear(n_obs, 64), nn.Tanh(), nn.Linear(64, 2 * n_act), NormalParamExtractor()
    )
    actor = ProbabilisticActor(
        TensorDictModule(body, in_keys=["observation"], out_keys=["loc", "scale"]),
        spec=env.action_spec,
        in_keys=["loc", "scale"],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": -1.0, "high": 1.0},
        return_log_prob=True,
    )
    critic = ValueOperator(
        nn.Sequential(nn.Linear(n_obs, 64), nn.Tanh(), nn.Linear(64, 1)),
        in_keys=["observation"],
    )
    return actor, critic


def test_collector_and_clip_ppo_loss_train_on_the_native_vector_env(one_torch_thread) -> None:
    from torchrl.collectors import Collector
    from torchrl.objectives import ClipPPOLoss
    from torchrl.objectives.value import GAE

    torch.manual_seed(0)
    n, frames_per_batch, iterations = 4, 256, 4
    env = GymWrapper(_vector(n, "Disabled"))
    actor, critic = _ppo_modules(env)
    advantage = GAE(gamma=0.99, lmbda=0.95, value_network=critic, average_gae=True)
    loss_module = ClipPPOLoss(actor, critic, clip_epsilon=0.2, entropy_coeff=1e-3)
    optimiser = torch.optim.Adam(loss_module.parameters(), lr=3e-4)
    collector = Collector(
        env,
        actor,
        frames_per_batch=frames_per_batch,
        total_frames=frames_per_batch * iterations,
        auto_register_policy_transforms=False,
    )
    before = [p.detach().clone() for p in loss_module.parameters()]
    batches, ends, updates = 0, 0, 0
    for batch in collector:
        batches += 1
        assert batch.batch_size == torch.Size([n, frames_per_batch // n])
        ends += _assert_resets_where_done(batch, frames_per_batch // n)[0]
        with torch.no_grad():
            advantage(batch)
        flat = batch.reshape(-1)
        for _ in range(2):  # epochs
            for rows in torch.randperm(flat.numel()).split(64):
                out = loss_module(flat[rows])
                loss = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
                assert torch.isfinite(loss)
                optimiser.zero_grad()
                loss.backward()
                optimiser.step()
                updates += 1
        collector.update_policy_weights_()
    collector.shutdown()
    assert batches == iterations and updates == iterations * 2 * (frames_per_batch // 64)
    # at most STEPS_PER_EPISODE steps per episode: at least this many ended in the run
    assert ends >= iterations * frames_per_batch // STEPS_PER_EPISODE - n
    after = list(loss_module.parameters())
    assert all(not torch.equal(a, b) for a, b in zip(before, after, strict=True))
    assert all(torch.isfinite(p).all() for p in after)
    env.close()
