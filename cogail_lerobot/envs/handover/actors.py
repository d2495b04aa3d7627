"""The handover's simulator workers as Ray actors, one env each, so one trainer's rollouts spread over the
cores of every node in a Ray cluster (``env.backend=ray``).

``ActorVectorEnv`` is gymnasium's ``AsyncVectorEnv`` with Ray actors for processes: the same same-step
autoreset (an ended episode's last observation and info under ``final_obs`` / ``final_info``, the next
episode's first observation in its place), the same masked resets and the same batching of observations and
infos, so ``HandoverVectorSim`` runs the same episodes for the same seeds on either backend.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from copy import deepcopy
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space, concatenate, create_empty_array, iterate

from cogail_lerobot.ray_cluster import connect


class EnvWorker:
    """One env inside a Ray actor, stepped with same-step autoreset as ``AsyncVectorEnv``'s workers are."""

    def __init__(self, make: Callable[[], gym.Env]) -> None:
        self.env = make()
        self.observation: Any = None

    def spaces(self) -> tuple[gym.Space, gym.Space]:
        return self.env.observation_space, self.env.action_space

    def reset(self, seed: int | None, options: dict | None) -> tuple[Any, dict]:
        self.observation, info = self.env.reset(seed=seed, options=options)
        return self.observation, info

    def current(self) -> tuple[Any, dict]:
        """The observation as it stands, for an env a masked reset leaves running."""
        return self.observation, {}

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict]:
        observation, reward, terminated, truncated, info = self.env.step(action)
        if terminated or truncated:
            first, reset_info = self.env.reset()
            info = {"final_info": info, "final_obs": observation, **reset_info}
            observation = first
        self.observation = observation
        return observation, reward, terminated, truncated, info

    def set_wrapper_attr(self, name: str, value: Any) -> None:
        self.env.set_wrapper_attr(name, value)


class ActorVectorEnv(VectorEnv):
    """``env_fns`` each built and stepped in its own Ray actor, spread over the cluster's nodes.

    Args:
        env_fns: functions that build the envs (pickled to the actors).
        address: the Ray cluster to join when this process is in none yet (see ``ray_cluster.connect``;
            ``None``: Ray's own choice, a new local instance when there is no cluster to find).
    """

    def __init__(self, env_fns: Sequence[Callable[[], gym.Env]], address: str | None = None) -> None:
        self._ray = connect(address, "env.backend=ray")
        # Ray's default actor resources: a CPU to be placed, none held once running, so the trainer's
        # self-play workers and its replay workers (open at the same time) never wait on each other.
        # SPREAD places them over the nodes rather than filling the driver's first.
        actor = self._ray.remote(EnvWorker).options(scheduling_strategy="SPREAD")
        self.workers = [actor.remote(make) for make in env_fns]
        self.num_envs = len(self.workers)
        self.metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}
        self.single_observation_space, self.single_action_space = self._ray.get(
            self.workers[0].spaces.remote()
        )
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._observations = create_empty_array(self.single_observation_space, n=self.num_envs, fn=np.zeros)

    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: dict | None = None
    ) -> tuple[Any, dict]:
        """As ``AsyncVectorEnv.reset``: ``options["reset_mask"]`` resets only the envs marked True."""
        seeds = [None] * self.num_envs if seed is None else seed
        if isinstance(seeds, int):
            seeds = [seeds + i for i in range(self.num_envs)]
        if len(seeds) != self.num_envs:
            raise ValueError(f"Got {len(seeds)} seeds for {self.num_envs} envs.")
        mask = np.ones(self.num_envs, dtype=bool)
        if options is not None and "reset_mask" in options:
            options = dict(options)
            mask = np.asarray(options.pop("reset_mask"), dtype=bool)
        calls = [
            worker.reset.remote(env_seed, options) if reset else worker.current.remote()
            for worker, env_seed, reset in zip(self.workers, seeds, mask, strict=True)
        ]
        results = self._ray.get(calls)
        infos: dict = {}
        for i, (_, info) in enumerate(results):
            infos = self._add_info(infos, info, i)
        return self._batch([observation for observation, _ in results]), infos

    def step(self, actions: np.ndarray) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict]:
        calls = [
            worker.step.remote(action)
            for worker, action in zip(self.workers, iterate(self.action_space, actions), strict=True)
        ]
        results = self._ray.get(calls)
        infos: dict = {}
        for i, result in enumerate(results):
            infos = self._add_info(infos, result[4], i)
        observations, rewards, terminated, truncated, _ = zip(*results, strict=True)
        return (
            self._batch(observations),
            np.array(rewards, dtype=np.float64),
            np.array(terminated, dtype=np.bool_),
            np.array(truncated, dtype=np.bool_),
            infos,
        )

    def set_attr(self, name: str, values: Any) -> None:
        """``name`` set to ``values[i]`` in env i (one value: in every env), through the env's wrappers."""
        if not isinstance(values, list | tuple):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"Got {len(values)} values of {name!r} for {self.num_envs} envs.")
        self._ray.get(
            [worker.set_wrapper_attr.remote(name, v) for worker, v in zip(self.workers, values, strict=True)]
        )

    def close_extras(self, **kwargs: Any) -> None:
        for worker in self.workers:
            self._ray.kill(worker)
        self.workers = []

    def _batch(self, observations: Sequence[Any]) -> Any:
        self._observations = concatenate(self.single_observation_space, observations, self._observations)
        return deepcopy(self._observations)
