"""Self-play episode streams and the rollout batch they fill.

``EpisodeStreams`` is the part of the environment that outlives one update: N simulated episodes (of
either env, see ``envs/simulators.py``), each one's K-frame history and its strategy code z (fixed for the
episode, drawn from the stratified prior when the episode starts). Episodes run on across update
boundaries, as in the original's single long-running env. ``Rollout`` holds one update's worth of (T, N)
tensors.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from cogail_lerobot.envs.fetch_quest.simulator import FetchQuestSim
from cogail_lerobot.envs.history import StateHistory
from cogail_lerobot.envs.simulators import Simulator

logger = logging.getLogger(__name__)


class StratifiedPrior:
    """z for new episodes: a grid of pivots visited in turn, each jittered uniformly.

    With the defaults (the original's) the pivots are the 5x5 grid over [-0.8, 0.8]² and the jitter is
    U(-0.2, 0.2) per dimension, so consecutive episodes cover [-1, 1]² evenly instead of clumping.
    """

    def __init__(
        self,
        latent_dim: int,
        rng: np.random.Generator,
        per_dim: int = 5,
        span: float = 0.8,
        jitter: float = 0.2,
    ):
        axis = np.linspace(-span, span, per_dim)
        grid = np.meshgrid(*([axis] * latent_dim), indexing="ij")
        # Without a code (MA-GAIL) there is one empty pivot.
        pivots = np.stack(grid, axis=-1).reshape(-1, latent_dim) if latent_dim else np.zeros((1, 0))
        self.pivots = pivots.astype(np.float32)
        self.rng, self.jitter, self.next_pivot = rng, jitter, 0

    def sample(self, n: int) -> np.ndarray:
        """(n, latent_dim) codes for n episodes starting now, in pivot order."""
        pivots = self.pivots[(self.next_pivot + np.arange(n)) % len(self.pivots)]
        self.next_pivot = int((self.next_pivot + n) % len(self.pivots))
        noise = self.rng.uniform(-self.jitter, self.jitter, size=pivots.shape)
        return (pivots + noise).astype(np.float32)


class ExpertCodePrior:
    """z for new episodes: ψ's codes of random expert samples, with ψ as it is when the episode starts.

    At evaluation the robot acts on the codes ψ infers from its partner, which alpha-1's classifier
    gathers into one cluster per strategy; the stratified prior spends most episodes on codes between the
    clusters, which no partner ever produces. Drawing the rollouts' codes where ψ puts the demonstrations
    trains the co-policy on the codes it will be given.
    """

    def __init__(self, psi: torch.nn.Module, obs: Tensor, human_actions: Tensor, rng: np.random.Generator):
        self.psi, self.obs, self.human_actions, self.rng = psi, obs, human_actions, rng
        self.next_pivot = 0  # no place to keep: each draw is independent

    @torch.no_grad()
    def sample(self, n: int) -> np.ndarray:
        """(n, latent_dim) codes of n expert samples drawn uniformly."""
        rows = torch.from_numpy(self.rng.integers(len(self.obs), size=n))
        return self.psi(self.obs[rows], self.human_actions[rows]).cpu().numpy().astype(np.float32)


@dataclass
class StreamStep:
    """What one step of all streams reports (arrays over the N streams)."""

    success: np.ndarray
    failure: np.ndarray
    """The episode ended without success before the cap (the handover's dropped hammer); never in
    Fetch-Quest."""
    truncated: np.ndarray
    final_obs: np.ndarray
    """(number of truncated streams, K*S): their history ending in the state the cap stopped them at."""


class EpisodeStreams:
    """N self-play episodes of ``sim`` advancing together; a finished one restarts with a fresh z."""

    def __init__(
        self,
        sim: Simulator,
        history: int,
        latent_dim: int,
        rng: np.random.Generator,
        prior: StratifiedPrior | ExpertCodePrior | None = None,
    ):
        """``prior`` draws each new episode's z; None is the original's ``StratifiedPrior``."""
        self.sim = sim
        states = sim.reset()
        self.history = StateHistory(sim.num_envs, history, states.shape[1])
        self.prior = prior if prior is not None else StratifiedPrior(latent_dim, rng)
        self.history.reset(states)
        self.z = self.prior.sample(sim.num_envs)

    def redraw_codes(self) -> None:
        """New codes for the episodes in flight (after a warm start has changed what the prior draws)."""
        self.z[...] = self.prior.sample(self.sim.num_envs)

    @property
    def obs(self) -> np.ndarray:
        """(N, K*S) current histories (a live buffer: copy before keeping it)."""
        return self.history.buffer

    @property
    def resumes_exactly(self) -> bool:
        """Whether ``state_dict`` holds the episodes in flight (only the 2D game's state is a few arrays)."""
        return isinstance(self.sim, FetchQuestSim)

    def step(self, actions: np.ndarray) -> StreamStep:
        result = self.sim.step(actions)
        done, d = result.done, self.history.state_dim
        final_obs = np.concatenate(
            [self.obs[result.truncated, d:], result.final_states[result.truncated]], axis=1
        )
        self.history.push(result.states, new_episode=done)
        if done.any():
            self.z[done] = self.prior.sample(int(done.sum()))
        failure = done & ~result.success & ~result.truncated
        return StreamStep(result.success, failure, result.truncated, final_obs)

    def state_dict(self) -> dict[str, np.ndarray]:
        """What a checkpoint keeps of the streams (arrays, for safetensors).

        Fetch-Quest: everything needed to continue these episodes exactly. The handover's robosuite
        scenes cannot be saved cheaply, so only the prior's place is kept and a resumed run starts fresh
        episodes (see ``load_state_dict``).
        """
        state = {"next_pivot": np.array([self.prior.next_pivot])}
        if not self.resumes_exactly:
            return state
        sim = self.sim
        return state | {
            "agents": sim.agents.copy(),
            "diamonds": sim.diamonds.copy(),
            "door_open": sim.door_open.copy(),
            "held": sim.held.copy(),
            "steps": sim.steps.copy(),
            "history": self.history.buffer.copy(),
            "z": self.z.copy(),
        }

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Continue from ``state_dict()``; without saved episodes the current (fresh) ones go on."""
        self.prior.next_pivot = int(state["next_pivot"][0])
        if not self.resumes_exactly:
            logger.info(
                "The %d %s episodes in flight when the checkpoint was written cannot be restored; the "
                "resumed run starts fresh episodes.",
                self.sim.num_envs,
                type(self.sim).__name__,
            )
            return
        sim = self.sim
        sim.agents[...] = state["agents"]
        sim.diamonds[...] = state["diamonds"]
        sim.door_open[...] = state["door_open"]
        sim.held[...] = state["held"]
        sim.steps[...] = state["steps"]
        self.history.restore(state["history"])
        self.z[...] = state["z"]


@dataclass
class Rollout:
    """One update's samples, (T, N) leading axes; rewards are filled in after the discriminator update."""

    obs: Tensor
    z: Tensor
    actions: Tensor
    log_probs: Tensor
    values: Tensor
    success: Tensor
    failure: Tensor
    """(T, N) the episode ended without success before the cap: nothing follows, as after a success."""
    truncated: Tensor
    bootstrap: Tensor
    """(T, N) value of the state a truncated episode stopped in (0 elsewhere): its return continues."""
    last_value: Tensor
    """(N,) value of the histories the next update starts from."""
    rewards: Tensor | None = None

    @property
    def terminated(self) -> Tensor:
        """(T, N) the episode ended for good (success or failure): its return stops there."""
        return self.success | self.failure

    @property
    def done(self) -> Tensor:
        return self.terminated | self.truncated

    def flat(self, name: str) -> Tensor:
        """A (T, N, ...) field as (T*N, ...)."""
        return getattr(self, name).flatten(0, 1)

    @classmethod
    def empty(
        cls, steps: int, num_envs: int, obs_dim: int, latent_dim: int, action_dim: int, device="cpu"
    ) -> Rollout:
        shape = (steps, num_envs)
        return cls(
            obs=torch.zeros(*shape, obs_dim, device=device),
            z=torch.zeros(*shape, latent_dim, device=device),
            actions=torch.zeros(*shape, action_dim, device=device),
            log_probs=torch.zeros(shape, device=device),
            values=torch.zeros(shape, device=device),
            success=torch.zeros(shape, dtype=torch.bool, device=device),
            failure=torch.zeros(shape, dtype=torch.bool, device=device),
            truncated=torch.zeros(shape, dtype=torch.bool, device=device),
            bootstrap=torch.zeros(shape, device=device),
            last_value=torch.zeros(num_envs, device=device),
        )
