"""The one adapter between the Python environments and the core's ``BatchEnv``.

:class:`HawkmothHoverEnv` (a batch of one), :class:`HawkmothVectorEnv` and the SB3 adapter
all hold a :class:`CoreAdapter`. It does, once for all of them:

- **configuration**: the keyword overrides, ``per_env`` and ``num_envs`` checked and turned
  into JSON ``EnvConfig``\\ s (one document shared by every env unless ``per_env`` differs;
  ``num_envs`` is bounded before anything is built), validated by the core as it builds the
  batch; an unknown keyword is an :class:`~hawkmoth_gym.errors.UnexpectedKeywordError`;
- **seeds**: an int seeds env ``i`` with ``seed + i``, a list one per env, None continues
  each stream, and an env never seeded draws a random seed;
- **resets** that are refused (a reset option the core rejects) leave every env exactly as
  it was;
- **infos**: the core's ``step_infos`` makes the info of the chosen mode (``"full"``,
  ``"flat"`` or ``"episode"``) ready-made on the common step (the single env's as Python
  scalars; the vector env's when every env contributes one), and ``step_list`` the SB3
  adapter's list of per-env infos, so a step does no per-entry Python work;
  :class:`InfoConverter` builds the batched info from the core's arrays otherwise (envs
  contributing unevenly, a reset within the step, list rendering), and its per-env form
  is the reference the tests hold the core's infos to;
- **pickling** and ``copy.deepcopy``: by the core's snapshot of every env (no replay of
  actions); a closed adapter comes back closed.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ._core import BatchEnv, ConfigError
from .config import SHORTCUTS, check_seed, config_tree
from .errors import config_error, config_type_error, invalid_state, unexpected_keyword
from .inputs import EnvResetOptions, parse_reset_options

#: Most environments one batch may hold (each is a simulator of its own: about 0.1 MB).
MAX_NUM_ENVS = 65_536

#: The info modes: ``"full"`` (nested ``reward_terms``), ``"flat"`` (``reward_terms/NAME``
#: keys, no nested dict) and ``"episode"`` (the flat entries only on the step that ends an
#: episode, else nothing).
INFO_MODES = ("full", "flat", "episode")

#: The core's per-step arrays (one row per env) that become info entries of the same name,
#: beside ``reward_terms``, in the infos' order: the core's list (``BatchEnv.step_info_keys``,
#: the keys of the infos ``BatchEnv.step_infos`` makes; the tests hold the two paths to the
#: same keys, types and values).
STEP_INFO_KEYS: tuple[str, ...] = tuple(BatchEnv.step_info_keys())


_count = np.count_nonzero


def check_num_envs(num_envs: Any, per_env: Sequence[Any] | None) -> int:
    """``num_envs`` as an int, checked: an integer in ``[1, MAX_NUM_ENVS]``; ``per_env`` (if
    given) a list of one dict per environment. :class:`~hawkmoth_gym.ConfigError` otherwise
    (a ``TypeError`` too for a wrong type), before anything is allocated."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
        raise config_type_error("num_envs", f"expected an integer >= 1, got {num_envs!r}")
    if not 1 <= num_envs <= MAX_NUM_ENVS:
        raise config_error(
            "num_envs", f"expected an integer in [1, {MAX_NUM_ENVS}], got {num_envs!r}"
        )
    n = int(num_envs)
    if per_env is None:
        return n
    if isinstance(per_env, (str, bytes, dict)) or not isinstance(per_env, Sequence):
        raise config_type_error("per_env", f"expected a list of {n} dicts, got {per_env!r}")
    if len(per_env) != n:
        raise config_error(
            "per_env", f"expected one dict per environment ({n}), got {len(per_env)}"
        )
    for i, entry in enumerate(per_env):
        if not isinstance(entry, dict):
            raise config_type_error(f"per_env[{i}]", f"expected a dict, got {entry!r}")
    return n


def check_info_mode(value: Any) -> str:
    """``value`` if it is one of :data:`INFO_MODES`, else a ConfigError naming ``info``."""
    if not isinstance(value, str):
        raise config_type_error("info", f"expected one of {INFO_MODES}, got {value!r}")
    if value not in INFO_MODES:
        raise config_error("info", f"expected one of {INFO_MODES}, got {value!r}")
    return value


def _keyword_path(keyword: str) -> str:
    """The dotted ``EnvConfig`` path a constructor keyword sets."""
    return ".".join(SHORTCUTS.get(keyword, tuple(keyword.split("__"))))


def typed_config_error(err: ConfigError, owner: str, keywords: Sequence[str]) -> ConfigError:
    """The core's ConfigError as Python would word it: an unknown field that one of
    ``keywords`` set becomes "``owner`` got an unexpected keyword argument 'k'" (a
    TypeError too), a value of the wrong type a :class:`ConfigTypeError`; else ``err``."""
    field, reason = getattr(err, "field", None) or "", getattr(err, "reason", None) or ""
    if reason.startswith("unknown field"):
        for keyword in keywords:
            path = _keyword_path(keyword)
            if field == path or field.startswith(path + "."):
                return unexpected_keyword(owner, keyword)
    if reason.startswith("invalid type"):
        return config_type_error(field, reason)
    return err


def build_configs(
    owner: str,
    num_envs: Any,
    config: Mapping[str, Any] | None,
    overrides: Mapping[str, Any],
    per_env: Sequence[Mapping[str, Any]] | None = None,
) -> list[str]:
    """The JSON ``EnvConfig`` of each env (not yet validated by the core: the batch does
    that as it is built). Without ``per_env`` every entry is the same string object."""
    n = check_num_envs(num_envs, per_env)
    if not per_env:
        text = _dumps(config_tree(dict(config) if config else None, **overrides))
        return [text] * n
    texts: dict[str, str] = {}
    out = []
    for entry in per_env:
        text = _dumps(config_tree(dict(config) if config else None, **{**overrides, **entry}))
        out.append(texts.setdefault(text, text))  # equal documents: one object
    return out


def _dumps(tree: dict[str, Any]) -> str:
    return json.dumps(tree, allow_nan=False)


def resolve_seeds(seed: Any, n: int) -> list[int | None]:
    """The seed policy: None → ``[None] * n`` (continue each stream), an int ``s`` →
    ``s + i`` for env ``i``, a sequence → one seed (or None) per env, each checked."""
    if seed is None:
        return [None] * n
    if isinstance(seed, (int, np.integer, str, bytes, bool)) or not hasattr(seed, "__iter__"):
        first = check_seed(seed)
        return [check_seed(first + i) for i in range(n)]
    seeds = [None if s is None else check_seed(s, f"seed[{i}]") for i, s in enumerate(seed)]
    if len(seeds) != n:
        raise config_error("seed", f"expected {n} seeds, got {len(seeds)}")
    return seeds


class InfoConverter:
    """The core's per-step info arrays → the env's info in one of :data:`INFO_MODES`.

    :meth:`entries` is the one place where the core's arrays become info entries; the
    per-env (:meth:`one`) and batched (:meth:`batched`) forms follow it (they are written
    out for speed: they run every step, so what does not change between steps, the keys
    and the kind of each entry, is worked out once).
    """

    def __init__(self, mode: str, term_names: Sequence[str]) -> None:
        self.mode = check_info_mode(mode)
        self.term_names = tuple(term_names)
        self._nested = mode == "full"
        self._episode_only = mode == "episode"
        self._flat_terms = tuple(f"reward_terms/{n}" for n in self.term_names)
        # the reward terms' keys in this mode, and their masks' (batched)
        self._term_keys = self.term_names if self._nested else self._flat_terms
        self._term_masks = tuple("_" + n for n in self._term_keys)
        self._value_masks = tuple((k, "_" + k) for k in STEP_INFO_KEYS)
        # per STEP_INFO_KEYS entry, whether the single env's info holds it as a Python
        # scalar: learnt from the first step's arrays (their ranks do not change)
        self._scalar: tuple[tuple[str, bool], ...] | None = None

    def entries(self, raw: Mapping[str, Any]) -> list[tuple[str, np.ndarray]]:
        """``(key, array with one row per env)`` of every entry, flat (``reward_terms``
        split into ``reward_terms/NAME``)."""
        out = list(zip(self._flat_terms, raw["reward_terms"].T, strict=True))
        out.extend((key, raw[key]) for key in STEP_INFO_KEYS)
        return out

    # --- one env ------------------------------------------------------------------

    def _kinds(self, raw: Mapping[str, Any]) -> tuple[tuple[str, bool], ...]:
        # Python scalars, except the termination reason, which stays the core's
        # numpy.uint8 code (SyncVectorEnv then stacks it with the native env's dtype),
        # and the state, a row.
        self._scalar = tuple(
            (key, raw[key].ndim == 1 and key != "termination_reason") for key in STEP_INFO_KEYS
        )
        return self._scalar

    def one(self, raw: Mapping[str, Any], i: int, ended: bool) -> dict[str, Any]:
        """Env ``i``'s info as the single env returns it (Python scalars; ``ended``: the
        step ended its episode, which the ``"episode"`` mode needs)."""
        if self._episode_only and not ended:
            return {}
        terms = raw["reward_terms"][i].tolist()
        if self._nested:
            out: dict[str, Any] = {"reward_terms": dict(zip(self.term_names, terms))}  # noqa: B905
        else:
            out = dict(zip(self._flat_terms, terms))  # noqa: B905
        for key, scalar in self._scalar or self._kinds(raw):
            out[key] = raw[key].item(i) if scalar else raw[key][i]
        return out

    # --- batched ------------------------------------------------------------------

    def batched(self, raw: Mapping[str, Any], rows: np.ndarray, ended: np.ndarray) -> dict:
        """What ``SyncVectorEnv`` makes of the single envs' infos of the envs in ``rows``
        (its ``_add_info``): every key with a mask ``_key`` (each mask an array of its
        own, as there), zeros elsewhere; ``{}`` if none. ``ended``: per env, its step
        ended the episode (the ``"episode"`` mode)."""
        if self._episode_only:
            rows = rows & ended
        count = _count(rows)  # ndarray.any() costs several times more on tiny arrays
        if count == 0:
            return {}
        terms = raw["reward_terms"]
        if count == rows.shape[0]:  # every env (the common step): the arrays as they are
            out = dict(zip(self._term_keys, terms.T))  # noqa: B905
        else:
            out = dict(zip(self._term_keys, np.where(rows[:, None], terms, 0.0).T))  # noqa: B905
        for m in self._term_masks:
            out[m] = rows.copy()
        if self._nested:
            out = {"reward_terms": out, "_reward_terms": rows.copy()}
        for key, m in self._value_masks:
            v = raw[key]
            if count != rows.shape[0]:
                where = rows.reshape(rows.shape + (1,) * (v.ndim - 1))
                v = np.where(where, v, np.zeros_like(v))
            out[key] = v
            out[m] = rows.copy()
        return out


class CoreAdapter:
    """One ``BatchEnv`` and what every wrapper does with it (see the module).

    ``configs``: the JSON ``EnvConfig`` of each env (:func:`build_configs`); ``owner``
    names the constructor in errors; ``autoreset``: the core's mode name; ``seeds``: the
    construction seeds (default 0 each; such envs count as never seeded).
    """

    def __init__(
        self,
        configs: Sequence[str],
        *,
        owner: str,
        keywords: Sequence[str] = (),
        threads: int = 1,
        autoreset: str = "off",
        max_episode_steps: int | None = None,
        seeds: Sequence[int] | None = None,
        info: str = "full",
    ) -> None:
        self._configs = list(configs)
        self._threads = int(threads)
        self._autoreset = autoreset
        self._max_episode_steps = max_episode_steps
        self.num_envs = len(self._configs)
        self.info = InfoConverter(info, BatchEnv.reward_term_names())
        try:
            self.core = self._new_core(seeds)
        except ConfigError as err:
            raise typed_config_error(err, owner, keywords) from None
        #: per env: seeded by a reset (or by the construction seeds)
        self.seeded = (
            np.zeros(self.num_envs, dtype=bool)
            if seeds is None
            else np.ones(self.num_envs, dtype=bool)
        )
        self._set_up()
        self.obs = np.zeros((self.num_envs, self.obs_dim), dtype=np.float32)
        self._render_substeps = 0
        self._config: dict[str, Any] | None = None

    def _new_core(self, seeds: Sequence[int] | None = None) -> BatchEnv:
        return BatchEnv(
            self._configs,
            list(seeds) if seeds is not None else [0] * self.num_envs,
            threads=self._threads,
            autoreset=self._autoreset,
            max_episode_steps=self._max_episode_steps,
        )

    def _set_up(self) -> None:
        core = self.core
        self.obs_dim, self.action_dim = core.obs_dim, core.action_dim
        self.obs_names = core.obs_names()
        self.action_names = core.action_names()
        self.reward_term_names = list(self.info.term_names)

    # --- configuration ------------------------------------------------------------

    @property
    def config(self) -> dict[str, Any]:
        """Env 0's normalised ``EnvConfig`` (every default filled in), a new dict."""
        return self.env_config(0)

    def env_config(self, i: int) -> dict[str, Any]:
        """Env ``i``'s normalised ``EnvConfig`` as a new dict."""
        text = self._configs[i]
        if i == 0 or text is self._configs[0]:
            if self._config is None:
                self._config = json.loads(BatchEnv.normalise_config(self._configs[0]))
            return json.loads(json.dumps(self._config))
        return json.loads(BatchEnv.normalise_config(text))

    @property
    def threads(self) -> int:
        return self._threads

    def set_render_substeps(self, k: int) -> None:
        """Records ``k`` poses per control step (``rgb_array_list`` rendering)."""
        self._render_substeps = int(k)
        self.core.set_render_substeps(k)

    # --- reset / step ---------------------------------------------------------------

    def fill_unseeded(
        self, seeds: list[int | None], mask: np.ndarray, draw: Callable[[], int]
    ) -> list[int | None]:
        """``seeds`` with a drawn seed for every masked env never seeded and given None."""
        out = list(seeds)
        for i in np.flatnonzero(mask & ~self.seeded):
            if out[i] is None:
                out[i] = int(draw())
        return out

    def reset(
        self,
        mask: np.ndarray,
        seeds: Sequence[int | None],
        options: Sequence[EnvResetOptions],
    ) -> np.ndarray:
        """Resets the envs of ``mask`` with ``seeds`` (None: continue the stream) and
        applies their reset ``options``; returns every env's observation (a new array,
        the other rows their last ones). If the core refuses an option, every env is
        put back exactly as it was and the error raised."""
        core = self.core
        reset_rows = np.flatnonzero(mask)
        with_options = [int(i) for i in reset_rows if not options[int(i)].empty]
        # only an option can be refused after the core reset the envs: then every env
        # reset now goes back to its snapshot
        backup = self._snapshots([int(i) for i in reset_rows]) if with_options else None
        try:
            obs = core.reset_masked(mask.tolist(), list(seeds))
            for i in with_options:
                obs[i] = options[i].apply(core, i, obs[i])
        except BaseException:
            if backup is not None:
                self._restore_rows(backup)
            raise
        new = self.obs.copy()
        new[mask] = obs[mask]
        self.obs = new
        self.seeded |= mask
        return new

    def reset_one(self, index: int, seed: Any, options: Any) -> np.ndarray:
        """Resets env ``index`` alone (``seed``: None or an int; ``options``: the single
        env's reset options) while the others go on; returns its observation (a copy)."""
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[index] = True
        seeds: list[int | None] = [None] * self.num_envs
        seeds[index] = resolve_seeds(seed, 1)[0]
        opts = parse_reset_options(options)[0]
        return self.reset(mask, seeds, [opts] * self.num_envs)[index].copy()

    def step(self, actions: np.ndarray) -> tuple:
        """One control step of every env: ``(obs, reward, terminated, truncated, raw)``
        with the core's arrays (``raw``: its info arrays)."""
        out = self.core.step(actions)
        self.obs = out[0]
        return out

    def step_infos(self, actions: np.ndarray, single: bool = False) -> tuple:
        """One control step of every env with its info made by the core in this adapter's
        info mode: ``(obs, reward, terminated, truncated, info, raw)``. ``single``: a batch
        of one, reward and flags as Python scalars and ``info`` the single env's; else
        ``info`` the batched info (:meth:`InfoConverter.batched` over the envs that
        contribute), or None when the envs contribute unevenly, with ``raw`` (the core's
        info arrays) to build it from, and ``obs`` the caller's to hand out (the adapter
        keeps a copy of its own)."""
        obs, reward, terminated, truncated, info, raw, own = self.core.step_infos(
            actions, self.info.mode, single
        )
        self.obs = obs if own is None else own
        return obs, reward, terminated, truncated, info, raw

    def step_list(self, actions: np.ndarray) -> tuple:
        """One control step of every env as a stable-baselines3 ``VecEnv`` returns it, the
        infos made by the core in this adapter's info mode: ``(obs, reward, dones, infos,
        reset)`` (``BatchEnv.step_list``)."""
        out = self.core.step_list(actions, self.info.mode)
        self.obs = out[0]
        return out

    # --- snapshots ----------------------------------------------------------------

    def _snapshots(self, rows: Sequence[int]) -> tuple[list[int], list[bytes], np.ndarray]:
        core = self.core
        return list(rows), [core.snapshot(i) for i in rows], core.ended.copy()

    def _restore_rows(self, backup: tuple[list[int], list[bytes], np.ndarray]) -> None:
        rows, snaps, ended = backup
        for i, snap in zip(rows, snaps, strict=True):
            self.core.restore(i, snap, bool(ended[i]))

    def state(self) -> dict[str, Any]:
        """The dynamic state of every env (the core's snapshots, the ended flags, the last
        observations, which envs were seeded): :meth:`load_state` puts an adapter of the
        same configurations into it, bit for bit."""
        rows = list(range(self.num_envs))
        _, snaps, ended = self._snapshots(rows)
        return {
            "snapshots": snaps,
            "ended": ended,
            "obs": self.obs.copy(),
            "seeded": self.seeded.copy(),
        }

    def load_state(self, state: Mapping[str, Any]) -> np.ndarray:
        """Puts every env into ``state`` (:meth:`state`), all or nothing: a malformed or
        foreign state raises (InvalidStateError / ConfigError) and changes nothing.
        Returns the observations."""
        n, d = self.num_envs, self.obs_dim
        if not isinstance(state, Mapping):
            raise config_type_error("snapshot", f"expected a dict, got {type(state).__name__}")
        missing = [k for k in ("snapshots", "ended", "obs", "seeded") if k not in state]
        if missing:
            raise config_error("snapshot", f"missing {missing} (not a snapshot of this version)")
        snaps = list(state["snapshots"])
        ended = np.asarray(state["ended"])
        obs = np.asarray(state["obs"])
        seeded = np.asarray(state["seeded"])
        if len(snaps) != n:
            raise invalid_state(
                "snapshots", f"expected one per environment ({n}), got {len(snaps)}"
            )
        if ended.shape != (n,) or seeded.shape != (n,):
            raise invalid_state(
                "ended", f"expected one per environment ({n}), got {ended.shape} / {seeded.shape}"
            )
        if ended.dtype != np.bool_ or seeded.dtype != np.bool_:
            raise config_type_error("snapshot", "`ended` and `seeded` must be bool arrays")
        if obs.shape != (n, d) or obs.dtype != np.float32:
            raise config_error(
                "snapshot", f"observations must be float32 ({n}, {d}), got {obs.dtype} {obs.shape}"
            )
        if not np.isfinite(obs).all():
            raise invalid_state("obs", "the last observations must be finite")
        if not all(isinstance(s, bytes) for s in snaps):
            raise config_type_error("snapshot", "each env's snapshot must be bytes")
        # the core validates every snapshot (finite, normalised, this config's fingerprint)
        # before it applies any
        self.core.restore_all(snaps, [bool(e) for e in ended])
        self.obs = obs.copy()
        self.seeded = seeded.copy()
        return self.obs.copy()

    # --- closing, pickling ----------------------------------------------------------

    @property
    def closed(self) -> bool:
        return bool(self.core.closed)

    def close(self) -> None:
        self.core.close()

    def __getstate__(self) -> dict[str, Any]:
        out = {k: v for k, v in self.__dict__.items() if k not in ("core", "_config")}
        out["_state"] = self.state()
        out["_closed"] = self.closed
        return out

    def __setstate__(self, state: dict[str, Any]) -> None:
        state = dict(state)
        dynamic, closed = state.pop("_state"), state.pop("_closed")
        self.__dict__.update(state)
        self._config = None
        self.core = self._new_core()
        self._set_up()
        if self._render_substeps:
            self.core.set_render_substeps(self._render_substeps)
        self.load_state(dynamic)
        if closed:
            self.core.close()


class AdapterOwner:
    """What every env built on a :class:`CoreAdapter` (its ``_adapter``) shares: the core,
    env 0's configuration, the info mode, closing (the renderer, then the core) and
    pickling (the adapter pickles itself by the core's snapshots; the renderer is rebuilt
    on the next render)."""

    _adapter: CoreAdapter
    # set on the class too: closing must work on an env whose __init__ raised
    _renderer: Any = None

    @property
    def _core(self) -> BatchEnv:
        """The core batch."""
        return self._adapter.core

    @property
    def config(self) -> dict[str, Any]:
        """Env 0's normalised ``EnvConfig`` (every default filled in), a new dict."""
        return self._adapter.config

    @property
    def info_mode(self) -> str:
        """The info mode (``"full"``, ``"flat"`` or ``"episode"``)."""
        return self._adapter.info.mode

    def _close_adapter(self) -> None:
        """Closes the renderer and the core (``step``/``reset`` raise EnvClosedError
        after); safe on an env whose constructor raised."""
        renderer = self._renderer
        if renderer is not None:
            renderer.close()
            self._renderer = None
        adapter = self.__dict__.get("_adapter")  # absent when __init__ raised
        if adapter is not None:
            adapter.close()

    def __getstate__(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if k != "_renderer"}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._renderer = None
