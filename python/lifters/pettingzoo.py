"""One factory as a PettingZoo ``ParallelEnv``: agents ``lifter_0 … lifter_{L-1}``, every
one acting at every decision, until the episode's time-out truncates them all.

``state()`` is the concatenation of every lifter's observation, for centralised critics
(MAPPO-style); its space is ``state_space``."""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from . import VecEnv


def parallel_env(scenario: str = "paper-6", **kwargs: Any) -> "LiftersParallelEnv":
    return LiftersParallelEnv(scenario, **kwargs)


class LiftersParallelEnv(ParallelEnv):
    metadata = {"name": "lifters_v0", "render_modes": ["rgb_array"], "is_parallelizable": True}

    def __init__(self, scenario: str = "paper-6", *, backend: str = "cpu", seed: int = 0, render_mode: str | None = None):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', not {render_mode!r}")
        # The ending step is reported with its own last observation (from final_obs); the
        # factory has already begun its next episode, which the next reset restarts.
        self._env = VecEnv(scenario, 1, backend=backend, seed=seed, autoreset="same_step")
        self.render_mode = render_mode
        self.possible_agents = [f"lifter_{i}" for i in range(self._env.num_lifters)]
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self.state_space = spaces.Box(-np.inf, np.inf, (self._env.num_lifters * self._env.obs_len,), np.float32)
        self._state = np.zeros(self.state_space.shape, np.float32)

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent: str) -> spaces.Space:
        return self._env.observation_space

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent: str) -> spaces.Space:
        return self._env.action_space

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs, _ = self._env.reset(seed=seed)
        self.agents = list(self.possible_agents)
        self._state = obs.reshape(-1).copy()
        return self._per_agent(obs), {a: {} for a in self.agents}

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise ValueError("the episode has ended: call reset() before step()")
        missing = [a for a in self.agents if a not in actions]
        unknown = [a for a in actions if a not in self._index]
        if missing or unknown:
            raise ValueError(f"actions needed for every agent: missing {missing}, unknown {unknown}")
        batch = np.stack([np.asarray(actions[a]) for a in self.possible_agents])
        obs, rewards, terminated, truncated, infos = self._env.step(batch)
        if truncated.any():
            obs = infos["final_obs"]
        self._state = obs.reshape(-1).copy()
        events = {k: v for k, v in infos.items() if isinstance(v, np.ndarray) and v.ndim == 1 and not k.startswith("_")}
        agents = self.agents
        out = (
            self._per_agent(obs),
            {a: float(rewards[i]) for i, a in enumerate(agents)},
            {a: bool(terminated[i]) for i, a in enumerate(agents)},
            {a: bool(truncated[i]) for i, a in enumerate(agents)},
            {a: {k: int(v[i]) for k, v in events.items()} for i, a in enumerate(agents)},
        )
        if truncated.any():
            self.agents = []
        return out

    def state(self) -> np.ndarray:
        return self._state.copy()

    def render(self):
        if self.render_mode is None:
            return None
        return self._env.render(0)

    def close(self) -> None:
        self._env.close()

    def _per_agent(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        # Copies: a PettingZoo user keeps observations across steps.
        return {a: obs[i].copy() for i, a in enumerate(self.possible_agents)}
