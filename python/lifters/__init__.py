"""lifters: thousands of digital factories in which robot lifters carry bricks from stock to
trucks, stepped together by a Rust simulator (on the CPU, or in WGSL compute shaders).

- :class:`VecEnv`: the batched core. Every lifter of every factory is one agent, in
  factory-major order, so ``obs.reshape(F, L, -1)`` is the per-factory view.
- :class:`lifters.gym.LiftersVectorEnv`: a ``gymnasium.vector.VectorEnv`` over it.
- :func:`lifters.pettingzoo.parallel_env`: one factory as a PettingZoo ``ParallelEnv``.
- :class:`Policy`: a policy trained by ``lifters train``, to evaluate or deploy.
"""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np
from gymnasium import spaces

from . import _lifters
from ._lifters import EVENT_COLUMNS, __version__

__all__ = ["VecEnv", "Policy", "EVENT_COLUMNS", "__version__"]

AUTORESET_MODES = ("next_step", "same_step")


def _gymnasium_autoreset(mode: str):
    from gymnasium.vector import AutoresetMode

    return AutoresetMode.NEXT_STEP if mode == "next_step" else AutoresetMode.SAME_STEP


class VecEnv:
    """``num_factories`` factories of ``scenario`` stepped together.

    ``scenario`` is a built-in name (``paper-1``, ``paper-4``, ``paper-6``, ``factory-N``,
    ``random-N``) or the path of a TOML file (``docs/scenarios.md``). Every episode ends by
    time-out, so ``terminated`` is always false and ``truncated`` true at an episode's end.

    The observations that ``reset`` and ``step`` return are a read-only **view** over the
    simulator's own buffer, not a copy: the next ``step`` or ``reset`` overwrites them.
    Copy them (``obs.copy()``) to keep them.

    ``autoreset`` follows Gymnasium 1.x: with ``"next_step"`` the step that ends an episode
    returns its last observation and the following step returns the new episode's first
    (that step's actions are ignored, its reward is 0); with ``"same_step"`` the ending
    step returns the new episode's first observation and puts the last one in
    ``infos["final_obs"]`` (masked by ``infos["_final_obs"]``). ``"next_step"`` needs the
    CPU backend.
    """

    def __init__(
        self,
        scenario: str | os.PathLike = "paper-6",
        num_factories: int = 1,
        *,
        backend: str = "cpu",
        seed: int = 0,
        autoreset: str = "next_step",
    ) -> None:
        if autoreset not in AUTORESET_MODES:
            raise ValueError(f"autoreset must be one of {AUTORESET_MODES}, not {autoreset!r}")
        if isinstance(num_factories, bool) or not isinstance(num_factories, (int, np.integer)):
            raise ValueError(f"num_factories must be an integer, not {num_factories!r}")
        self._core = _lifters.CoreVecEnv(os.fspath(scenario), int(num_factories), backend, int(seed), autoreset)
        core = self._core
        self.scenario = core.scenario_name
        self.backend = backend
        self.autoreset = autoreset
        self.num_factories = core.num_factories
        self.num_lifters = core.lifters
        self.num_agents = core.num_factories * core.lifters
        self.obs_len = core.obs_len
        self.decision_period = core.decision_period
        self.max_decisions = core.max_decisions
        self.continuous = core.continuous
        self.metadata = {"render_modes": ["rgb_array"], "autoreset_mode": _gymnasium_autoreset(autoreset)}
        # Per agent. Observations are unbounded floats (positions, distances, ray
        # fractions, flags; docs/observations.md).
        self.observation_space = spaces.Box(-np.inf, np.inf, (self.obs_len,), np.float32)
        if self.continuous:
            self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        else:
            self.action_space = spaces.Discrete(core.action_dim)
        self._obs = core.observations()
        self._closed = False

    # -- the Gymnasium-style API -------------------------------------------------------

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Every factory at the start of episode 0. With ``seed``, the scenario loaded with
        that seed, as ``lifters simulate --seed`` would."""
        self._check_open()
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))):
            raise ValueError(f"seed must be an integer or None, not {seed!r}")
        self._core.reset(None if seed is None else int(seed))
        return self._obs, {}

    def step(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One decision of every agent: ``(obs, rewards, terminated, truncated, infos)``.

        Discrete scenarios take integer actions shaped ``[num_agents]`` (or
        ``[num_factories, num_lifters]``); continuous ones ``[num_agents, 2]`` velocities in
        ``[-1, 1]``."""
        self._check_open()
        core = self._core
        if self.continuous:
            core.step_continuous(self._continuous_actions(actions))
        else:
            core.step_discrete(self._discrete_actions(actions))
        rewards, truncated, events = core.outputs()
        infos = self._infos(truncated, events)
        return self._obs, rewards, np.zeros(self.num_agents, dtype=bool), truncated, infos

    def render(self, factory: int = 0, width: int = 640, full: bool = False) -> np.ndarray:
        """Factory ``factory`` seen from above, ``uint8[height, width, 3]``."""
        self._check_open()
        if not 0 <= factory < self.num_factories:
            raise ValueError(f"factory {factory} does not exist: there are {self.num_factories}")
        return self._core.render(int(factory), int(width), bool(full))

    def close(self) -> None:
        self._closed = True

    # -- beyond Gymnasium --------------------------------------------------------------

    def random_actions(self, t: int) -> np.ndarray:
        """The moves ``lifters simulate --policy random`` makes at decision ``t``."""
        return self._core.random_actions(int(t))

    def action_masks(self) -> np.ndarray:
        """``bool[agents, actions]``, True where an action is allowed (SB3-contrib's
        ``action_masks()``): every move but those that would run into a wall, a rack, a
        truck, a machine or a human during the next decision (``mask_moves``)."""
        self._check_open()
        return self._core.action_masks()

    def summary(self) -> dict[str, Any]:
        """Totals since the last reset, as ``lifters simulate --json`` prints them."""
        return json.loads(self._core.summary())

    # -- helpers -----------------------------------------------------------------------

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError("this VecEnv is closed")

    def _discrete_actions(self, actions) -> np.ndarray:
        a = np.asarray(actions)
        if a.shape == (self.num_factories, self.num_lifters):
            a = a.reshape(-1)
        if a.shape != (self.num_agents,):
            raise ValueError(
                f"actions must have shape ({self.num_agents},) (factories × lifters), got {a.shape}"
            )
        if a.dtype.kind not in "iu":
            raise ValueError(f"discrete actions must be integers, got dtype {a.dtype}")
        n = self.action_space.n
        if a.min() < 0 or a.max() >= n:
            i = int(np.flatnonzero((a < 0) | (a >= n))[0])
            raise ValueError(f"action {a[i]} for agent {i} is not one of the {n} discrete actions (0..{n - 1})")
        return np.ascontiguousarray(a, dtype=np.uint32)

    def _continuous_actions(self, actions) -> np.ndarray:
        a = np.asarray(actions)
        if a.shape != (self.num_agents, 2):
            raise ValueError(f"actions must have shape ({self.num_agents}, 2) (vx, vy per agent), got {a.shape}")
        if a.dtype.kind != "f":
            raise ValueError(f"continuous actions must be floats, got dtype {a.dtype}")
        if not np.all(np.isfinite(a)):
            i = int(np.flatnonzero(~np.isfinite(a).all(axis=1))[0])
            raise ValueError(f"action of agent {i} is {a[i]}, not finite")
        return np.ascontiguousarray(a, dtype=np.float32)

    def _infos(self, truncated: np.ndarray, events: np.ndarray) -> dict[str, Any]:
        core = self._core
        infos: dict[str, Any] = {name: events[:, i] for i, name in enumerate(EVENT_COLUMNS)}
        if truncated.any():
            # What gymnasium.wrappers.vector.RecordEpisodeStatistics writes, which
            # CleanRL's logging reads: infos["episode"]["r"][infos["_episode"]].
            returns, lengths = core.episodes()
            infos["episode"] = {"r": returns, "l": lengths.astype(np.int32)}
            infos["_episode"] = truncated.copy()
            if self.autoreset == "same_step":
                infos["final_obs"] = core.final_obs()
                infos["_final_obs"] = truncated.copy()
        return infos


class Policy:
    """A policy trained by ``lifters train`` (``runs/R/policy.bin``), run by the same burn
    network on the CPU.

    ``act(obs)`` takes ``float32[n, obs_len]`` and returns ``uint32[n]`` actions (or
    ``float32[n, 2]`` for continuous scenarios). A recurrent policy keeps each row's memory
    between calls; pass ``ended`` (one bool per row) where an episode has just ended."""

    def __init__(self, core) -> None:
        self._core = core
        self.obs_len = core.obs_len
        self.action_dim = core.action_dim
        self.continuous = core.continuous
        self.scenario = core.scenario
        self.recurrent = core.recurrent

    @classmethod
    def load(cls, path: str | os.PathLike, seed: int = 0) -> "Policy":
        """`seed` seeds the sampling of `act(deterministic=False)` as the command line's
        `--seed` does."""
        return cls(_lifters.CorePolicy.load(os.fspath(path), int(seed)))

    def act(self, obs, deterministic: bool = True, ended=None, action_masks=None) -> np.ndarray:
        """Actions for ``obs``. A policy trained with ``mask_unsafe_moves`` needs
        ``action_masks`` (``VecEnv.action_masks()``); one trained without it ignores them,
        since its training never saw them."""
        o = np.asarray(obs)
        if o.ndim == 1:
            o = o.reshape(1, -1)
        if o.ndim != 2:
            raise ValueError(f"observations must be [n, {self.obs_len}], got shape {np.shape(obs)}")
        if o.shape[1] != self.obs_len:
            raise ValueError(f"the policy takes {self.obs_len} observation floats per agent, got {o.shape[1]}")
        e = None if ended is None else np.ascontiguousarray(ended, dtype=bool).reshape(-1)
        m = None if action_masks is None else np.ascontiguousarray(action_masks, dtype=bool).reshape(o.shape[0], -1)
        return self._core.act(np.ascontiguousarray(o, dtype=np.float32), bool(deterministic), e, m)

    def reset(self) -> None:
        """Forgets every row's memory."""
        self._core.reset()
