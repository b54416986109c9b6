"""``LiftersVectorEnv``: a ``gymnasium.vector.VectorEnv`` with one sub-environment per
lifter (every lifter of every factory; one shared policy acts for all of them), so code
written for Gymnasium's vector API, CleanRL's ``ppo.py`` for instance, runs unchanged."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import VectorEnv
from gymnasium.vector.utils import batch_space

from . import VecEnv


class LiftersVectorEnv(VectorEnv):
    """``num_factories × lifters`` sub-environments of ``scenario``, factory-major.

    Seeding: the whole batch has one seed (factories and lifters draw from counter-based
    streams keyed by their index), so ``reset(seed=s)`` takes an int; a list of seeds is
    accepted as Gymnasium's utilities pass one, and its first entry is used.

    The observations returned are a read-only view that the next ``step`` overwrites (see
    :class:`lifters.VecEnv`)."""

    def __init__(
        self,
        scenario: str = "paper-6",
        num_factories: int = 1,
        *,
        backend: str = "cpu",
        seed: int = 0,
        autoreset: str = "next_step",
        render_factory: int = 0,
    ) -> None:
        self.env = VecEnv(scenario, num_factories, backend=backend, seed=seed, autoreset=autoreset)
        self.num_envs = self.env.num_agents
        self.single_observation_space = self.env.observation_space
        self.single_action_space = self.env.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = dict(self.env.metadata)
        self.render_mode = "rgb_array"
        self.render_factory = render_factory
        self.spec = None

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        if isinstance(seed, (list, tuple)):
            if len(seed) != self.num_envs:
                raise ValueError(f"reset got {len(seed)} seeds for {self.num_envs} sub-environments")
            seed = seed[0]
        return self.env.reset(seed=seed)

    def step(self, actions):
        return self.env.step(actions)

    def render(self) -> np.ndarray:
        return self.env.render(self.render_factory)

    def close_extras(self, **kwargs: Any) -> None:
        self.env.close()
