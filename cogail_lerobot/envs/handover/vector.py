"""Batched handover rollouts across processes, with the interface of the 2D simulator ``FetchQuestSim``.

MuJoCo steps one scene at a time, ~20 ms of it in robosuite's Python controller, so the batch is spread
over processes with gymnasium's ``AsyncVectorEnv``: one env per process, one process per core (or, with
``backend="ray"``, over Ray actors on the cores of a cluster's nodes: ``actors.ActorVectorEnv``). Finished
episodes reset themselves inside ``step`` (gymnasium's same-step autoreset), as ``FetchQuestSim``'s do,
and the GAIL trainer can drive either simulator; ``envs.history.StateHistory`` keeps the K-frame
histories of these states as well.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial

import numpy as np
from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv
from gymnasium.wrappers import TimeLimit

from cogail_lerobot.envs.fetch_quest.simulator import StepResult
from cogail_lerobot.envs.handover import BACKENDS, DEFAULT_CONTROLLER, MAX_STEPS
from cogail_lerobot.envs.handover.env import HandoverEnv
from cogail_lerobot.envs.handover.state import ACTION_DIM, STATE_DIM
from cogail_lerobot.envs.handover.task import HOLD_STEPS


@dataclass
class HandoverStepResult(StepResult):
    """``StepResult`` plus the handover's third way to end: a failure (which is not a time limit, so
    a trainer must not bootstrap it)."""

    failure: np.ndarray
    """(N,) bool: the episode ended because the hammer dropped or the physics became unstable."""
    unstable: np.ndarray
    """(N,) bool: the failure was a physics instability (MuJoCo reset its state)."""

    @property
    def done(self) -> np.ndarray:
        return self.success | self.truncated | self.failure


RoleSetting = int | None | Sequence[int | None]
"""A role for every env (0 or 1; ``None`` draws it per episode), or one per env."""


class HandoverVectorSim:
    """N handover episodes in N worker processes; finished ones reset themselves inside ``step``.

    Args:
        num_envs: episodes run at once, one process each (default: one per core; more than the cores
            just take turns).
        roles: who gives, for all envs or per env: 0, 1, or ``None`` to draw it per episode.
        max_steps: episode cap (gymnasium's ``TimeLimit``).
        seed: seeds the first episode of env i with ``seed + i``; later episodes continue each env's stream.
        context: multiprocessing start method of the workers (default: see ``worker_context``).
        in_process: step the envs one after the other in this process instead (gymnasium's
            ``SyncVectorEnv``, whose ``envs`` are then at hand): for code that must read the simulations.
        render_mode: the envs' ``render_mode`` (``"rgb_array"``: each env's ``render()`` draws its camera).
        backend: what the workers are: "process" (this machine's processes) or "ray" (Ray actors spread
            over the nodes of the cluster; the same episodes for the same seeds).
        hard_reset: rebuild each env's model at every reset instead of swapping the hammer (see
            ``HandoverEnv``; the same episodes, ~40x slower resets).
        controller: the arms' controller, ``"osc"`` or ``"osc_held"`` (see ``envs.handover.CONTROLLERS``).
        ray_address: with "ray", the cluster to join when this process is in none yet (default: Ray's own
            choice, see ``ray.init``: ``$RAY_ADDRESS``, the cluster started on this node, else a new one).
    """

    def __init__(
        self,
        num_envs: int | None = None,
        roles: RoleSetting = 0,
        max_steps: int = MAX_STEPS,
        hold_steps: int = HOLD_STEPS,
        hard_reset: bool = False,
        seed: int | None = None,
        context: str | None = None,
        in_process: bool = False,
        render_mode: str | None = None,
        backend: str = "process",
        ray_address: str | None = None,
        controller: str = DEFAULT_CONTROLLER,
    ):
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}.")
        if in_process and backend != "process":
            raise ValueError(
                f"in_process=True steps the envs in this process; it takes no {backend} workers."
            )
        if context is None and not in_process and backend == "process":
            worker_context(HandoverEnv.__module__)
            context = "forkserver"
        num_envs = (os.cpu_count() or 1) if num_envs is None else num_envs
        if num_envs < 1:
            raise ValueError(f"num_envs must be at least 1, got {num_envs}.")
        if max_steps < 1:
            raise ValueError(f"max_steps must be at least 1, got {max_steps}.")
        self.num_envs, self.max_steps = num_envs, max_steps
        per_env = _per_env(roles, num_envs)
        for role in per_env:
            HandoverEnv.check_role_setting(role)
        make = [
            partial(_make_env, role, max_steps, hold_steps, hard_reset, render_mode, controller)
            for role in per_env
        ]
        if in_process:
            self.envs = SyncVectorEnv(make, autoreset_mode=AutoresetMode.SAME_STEP)
        elif backend == "ray":
            from cogail_lerobot.envs.handover.actors import ActorVectorEnv

            self.envs = ActorVectorEnv(make, ray_address)
        else:
            self.envs = AsyncVectorEnv(make, autoreset_mode=AutoresetMode.SAME_STEP, context=context)
        self.roles = np.zeros(num_envs, dtype=np.int64)
        """(N,) who gives in each env's current episode."""
        self.steps = np.zeros(num_envs, dtype=np.int64)
        """(N,) steps taken in each env's current episode."""
        self._states = np.zeros((num_envs, STATE_DIM), dtype=np.float32)
        self._seed = seed
        self.reset()

    def reset(self, mask: np.ndarray | None = None) -> np.ndarray:
        """Reset all episodes (or those where ``mask`` is True); returns the (N, 28) states."""
        options = None
        if mask is not None:
            mask = np.asarray(mask, dtype=bool)
            if mask.shape != (self.num_envs,):
                raise ValueError(f"mask must have shape ({self.num_envs},), got {mask.shape}.")
            if not mask.any():
                return self._states.copy()
            options = {"reset_mask": mask}
        seeds = None if self._seed is None else [self._seed + i for i in range(self.num_envs)]
        self._seed = None
        obs, info = self.envs.reset(seed=seeds, options=options)
        chosen = slice(None) if mask is None else mask
        self._states[chosen] = obs["agent_pos"][chosen]
        self.roles[chosen] = info["role"][chosen]
        self.steps[chosen] = 0
        return self._states.copy()

    def reset_to_scenes(self, seeds: Sequence[int], roles: Sequence[int]) -> np.ndarray:
        """Start env i's episode from the scene seed ``seeds[i]`` draws in role ``roles[i]``; returns the
        (N, 28) first states. Later episodes continue each env's own stream."""
        self.set_roles([int(r) for r in roles])
        obs, info = self.envs.reset(seed=[int(s) for s in seeds])
        if not np.array_equal(info["role"], roles):
            raise RuntimeError(f"The handover workers started roles {info['role']} instead of {roles}.")
        self._states = obs["agent_pos"].astype(np.float32)
        self.roles[:] = info["role"]
        self.steps[:] = 0
        return self._states.copy()

    def states(self) -> np.ndarray:
        """(N, 28) states of the episodes now running (as ``FetchQuestSim.states``)."""
        return self._states.copy()

    def set_roles(self, roles: RoleSetting) -> None:
        """Who gives in each env's episodes from its next reset on (0, 1 or ``None``: drawn per episode)."""
        per_env = _per_env(roles, self.num_envs)
        for role in per_env:
            HandoverEnv.check_role_setting(role)
        self.envs.set_attr("role_setting", per_env)

    def step(self, actions: np.ndarray) -> HandoverStepResult:
        """Advance every episode by one joint action (N, 14): the human's arm first, then the robot's."""
        actions = np.asarray(actions, dtype=np.float32)
        if actions.shape != (self.num_envs, ACTION_DIM):
            raise ValueError(f"actions must have shape ({self.num_envs}, {ACTION_DIM}), got {actions.shape}.")
        if not np.isfinite(actions).all():
            rows = np.flatnonzero(~np.isfinite(actions).all(axis=1))
            raise ValueError(
                f"actions of envs {rows[:5].tolist()} contain NaN or inf; the arms need finite deltas."
            )
        obs, _, terminated, truncated, info = self.envs.step(actions)
        states = obs["agent_pos"].copy()
        done = terminated | truncated
        final_states = states.copy()
        success = np.zeros(self.num_envs, dtype=bool)
        unstable = np.zeros(self.num_envs, dtype=bool)
        self.steps += 1
        if done.any():
            ended = np.flatnonzero(done)
            final = info["final_info"]
            for i in ended:
                final_states[i] = info["final_obs"][i]["agent_pos"]
            success[ended] = final["is_success"][ended]
            unstable[ended] = final["failure"][ended] == "unstable"
            self.steps[ended] = 0
        failure = terminated & ~success
        self.roles[:] = info["role"]
        self._states = states
        return HandoverStepResult(
            states=states.copy(),
            success=success,
            truncated=truncated & ~terminated,
            final_states=final_states,
            failure=failure,
            unstable=unstable,
        )

    def close(self) -> None:
        self.envs.close()

    def __enter__(self) -> HandoverVectorSim:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def worker_context(preload: str) -> multiprocessing.context.BaseContext:
    """The start method of the project's worker processes: forks of a clean server process that has
    ``preload`` (robosuite, and the torch that the package imports) loaded once.

    Forking the caller itself can deadlock when it runs threads by then (a trainer does), and spawning
    re-imports everything per worker. Like any non-fork start, it needs the caller's script to guard its
    entry point with ``if __name__ == "__main__":``."""
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload([preload])
    return context


def _per_env(roles: RoleSetting, num_envs: int) -> list[int | None]:
    if roles is None or isinstance(roles, int | np.integer):
        return [roles] * num_envs
    roles = list(roles)
    if len(roles) != num_envs:
        raise ValueError(f"Got {len(roles)} roles for {num_envs} envs; give one role, or one per env.")
    return roles


def _make_env(
    role: int | None,
    max_steps: int,
    hold_steps: int,
    hard_reset: bool,
    render_mode: str | None,
    controller: str,
) -> TimeLimit:
    env = HandoverEnv(
        role=role,
        render_mode=render_mode,
        hold_steps=hold_steps,
        hard_reset=hard_reset,
        controller=controller,
    )
    return TimeLimit(env, max_steps)
