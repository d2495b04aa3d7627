"""Human partners the robot never trained with: a behaviour-cloned human model and the scripted human.

Both play the human half of N episodes at once from a per-episode strategy label, and both can change
an episode's strategy mid-game (``set_strategy``), which the strategy-switch protocol uses.

- ``BcHuman`` is cloned from the held-out split only, as Overcooked-AI's human proxy is fitted on data
  the agent never saw: per strategy label, the (K-frame history, human action) samples of its held-out
  demonstrations (``data.expert.load_expert_data``), and at each step the human action of the sample
  whose history is nearest to the current one. A regressor trained by MSE (the ``cogail_bc`` network
  and warm start) cannot serve here: it averages the demonstrations' moves, and near the one-cell
  corridors and buttons its small predicted deltas round to 0 on the game's 0.1 grid, so it stops a
  few tenths short of a door for good (it never completed an episode, not even with its own robot
  half). A nearest neighbour plays recorded, exact moves. One memory per strategy, because from the
  start state every strategy shares a joint memory would pick whichever strategy happens to be
  nearest. Gaussian noise from each episode's seed makes episodes of one strategy differ.
- ``ScriptedPartner`` is the project's scripted demonstrator playing the human alone (the env's
  ``experts.<env>.ScriptedHuman``), closed-loop on the game, with noise seeds the dataset's
  demonstrations never used (``check_unused_seeds``).
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from cogail_lerobot.data.expert import load_expert_data
from cogail_lerobot.data.metadata import DatasetMetadata
from cogail_lerobot.data.recipes import MAX_SPLITS, SEED_BLOCK
from cogail_lerobot.envs.simulators import FETCH_QUEST, Simulator, TrainingEnv

PARTNER_KINDS = ("bc", "scripted")
PARTNER_SEED_BASE = 1_000_000_000
"""First noise seed of the evaluation partners: far above the seed blocks of scripted recipes with
small seeds (recipe seed s uses [s * MAX_SPLITS * SEED_BLOCK, (s + 1) * MAX_SPLITS * SEED_BLOCK))."""


def scene_roles(count: int, episodes: int) -> np.ndarray:
    """(count,) roles of ``count`` episodes in blocks of ``episodes`` (one strategy or pair each), where
    the role is the scene's: each block alternates 0, 1, 0, ..."""
    return np.tile(np.arange(episodes) % 2, count // episodes).astype(np.int64)


def partner_seeds(eval_seed: int, count: int, base: int = PARTNER_SEED_BASE) -> np.ndarray:
    """Noise seeds of the ``count`` partner episodes of one evaluation seed (a block of its own)."""
    start = base + eval_seed * SEED_BLOCK
    return np.arange(start, start + count, dtype=np.int64)


def check_unused_seeds(metadata: DatasetMetadata, seeds: np.ndarray) -> None:
    """Refuse partner noise seeds that the dataset's scripted demonstrations could have drawn."""
    recipe = metadata.recipe
    used = {record.source_id for record in metadata.episodes}
    clash = sorted(used.intersection(seeds.tolist()))
    if recipe.get("source") in ("scripted", "handover_scripted"):
        first = int(recipe.get("seed", 0)) * MAX_SPLITS * SEED_BLOCK
        inside = seeds[(seeds >= first) & (seeds < first + MAX_SPLITS * SEED_BLOCK)]
        clash = sorted(set(clash) | set(inside.tolist()))
    if clash:
        raise ValueError(
            f"Partner noise seeds {clash[:5]} fall among the seeds the dataset's demonstrations were drawn "
            f"from (recipe seed {recipe.get('seed')}), so the scripted partner would replay training-time "
            "behaviour; pick other ones with --partner_seed_base."
        )


def unused_partner_seeds(metadata: DatasetMetadata, count: int, base: int | None = None) -> np.ndarray:
    """``count`` noise seeds of evaluation seed 0's block from ``base`` (default ``PARTNER_SEED_BASE``),
    refused if the dataset of ``metadata`` could have drawn them."""
    seeds = partner_seeds(0, count, PARTNER_SEED_BASE if base is None else base)
    check_unused_seeds(metadata, seeds)
    return seeds


def episode_noise(seeds: Sequence[int], steps: int, dim: int = 2) -> np.ndarray:
    """(T, N, dim) standard normal draws, episode i's from ``np.random.default_rng(seeds[i])``."""
    return np.stack([np.random.default_rng(int(s)).standard_normal((steps, dim)) for s in seeds], axis=1)


@dataclass
class BcMemory:
    """The held-out samples one strategy's BC human plays from."""

    obs: torch.Tensor
    """(M, K*S) histories."""
    human_actions: torch.Tensor
    """(M, A_H) the human action recorded after each history."""
    episodes: list[int]
    history: int
    """Frames per history (K)."""


def fit_bc_humans(
    dataset: LeRobotDataset,
    episodes_by_strategy: Mapping[int, Sequence[int]],
    history: int,
    device: str = "cpu",
) -> dict[int, BcMemory]:
    """One memory of (history, human action) samples per strategy label, from that label's episodes."""
    memories = {}
    for strategy, episodes in sorted(episodes_by_strategy.items()):
        episodes = [int(e) for e in episodes]
        if not episodes:
            raise ValueError(
                f"No held-out episode has strategy {strategy}, so no BC human can play it; evaluate with "
                "--strategies naming only labels the split holds."
            )
        samples = load_expert_data(dataset, episodes, history, with_labels=False).to(torch.device(device))
        human = samples.actions[:, : samples.actions.shape[1] // 2]
        memories[strategy] = BcMemory(samples.obs, human, episodes, history)
    return memories


class BcHuman:
    """The nearest held-out sample's human action for each episode's strategy, plus seeded noise."""

    def __init__(
        self,
        memories: Mapping[int, BcMemory],
        strategies: np.ndarray,
        seeds: np.ndarray,
        noise_std: float,
        max_steps: int,
    ):
        missing = sorted(set(np.unique(strategies).tolist()) - set(memories))
        if missing:
            raise ValueError(f"No BC human was fitted for strategies {missing}; fitted: {sorted(memories)}.")
        self.memories = dict(memories)
        first = next(iter(self.memories.values()))
        self.history, self.human_dim = first.history, first.human_actions.shape[1]
        """The K frames of history the engine keeps for it, and its action size."""
        self.strategies = np.array(strategies, dtype=np.int64)
        self.noise = noise_std * episode_noise(seeds, max_steps, self.human_dim).astype(np.float32)
        self._rows = np.arange(len(self.strategies))

    def set_strategy(self, mask: np.ndarray, strategies: np.ndarray) -> None:
        """From the next step on, episodes where ``mask`` holds play ``strategies`` (N,)."""
        self.strategies = np.where(mask, strategies, self.strategies)

    def act(self, sim: Simulator, obs: np.ndarray) -> np.ndarray:
        actions = np.empty((len(obs), self.human_dim), dtype=np.float32)
        for strategy, memory in self.memories.items():
            rows = self.strategies == strategy
            if rows.any():
                query = torch.from_numpy(obs[rows]).to(memory.obs.device)
                nearest = torch.cdist(query, memory.obs).argmin(dim=1)
                actions[rows] = memory.human_actions[nearest].cpu().numpy()
        steps = np.minimum(sim.steps, len(self.noise) - 1)
        return actions + self.noise[steps, self._rows]


class ScriptedPartner:
    """The env's scripted demonstrator's human (``experts.<env>.ScriptedHuman``) as a ``Partner``."""

    reads_simulation = True
    """It reads the game itself, so a handover simulator must keep its scenes in this process."""
    history = 1

    def __init__(self, strategies: np.ndarray, seeds: np.ndarray, env: TrainingEnv = FETCH_QUEST):
        experts = importlib.import_module(env.experts)
        self.human = experts.ScriptedHuman(
            np.asarray(strategies, dtype=np.int64), np.asarray(seeds, np.int64)
        )

    @property
    def strategies(self) -> np.ndarray:
        """(N,) strategy each episode plays now: a switch waits (Fetch-Quest) or happens only while the
        strategy is still open, and is dropped once it is not (a diamond held, the hammer offered)."""
        return np.asarray(self.human.strategies)

    def set_strategy(self, mask: np.ndarray, strategies: np.ndarray) -> None:
        self.human.set_strategy(mask, strategies)

    def act(self, sim: Simulator, obs: np.ndarray) -> np.ndarray:
        return self.human.act(sim)


def make_partner(
    kind: str,
    strategies: np.ndarray,
    seeds: np.ndarray,
    bc_memories: Mapping[int, BcMemory] | None = None,
    noise_std: float = 0.0,
    max_steps: int = 300,
    env: TrainingEnv = FETCH_QUEST,
) -> BcHuman | ScriptedPartner:
    """A partner of ``kind`` ("bc" or "scripted") for one batch of episodes of ``env``."""
    if kind == "scripted":
        return ScriptedPartner(strategies, seeds, env)
    if kind == "bc":
        if bc_memories is None:
            raise ValueError("A BC partner needs the BC human memories (fit_bc_humans).")
        return BcHuman(bc_memories, strategies, seeds, noise_std, max_steps)
    raise ValueError(f"Unknown partner {kind!r}; choose one of {PARTNER_KINDS}.")
