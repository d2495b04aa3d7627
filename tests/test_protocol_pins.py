"""Same seed, same episodes: a few rollouts of every Fetch-Quest step loop, pinned to recorded values.

The values were recorded from the loops as they stand, with the shipped alpha-1 checkpoint, so a change
to how episodes are played (one shared engine in place of one loop per protocol) must leave each of
them exactly where it is: which episodes are won, in how many steps, who held a diamond when.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from cogail_lerobot.demo import SHIPPED_CHECKPOINT
from cogail_lerobot.envs.fetch_quest.simulator import FetchQuestSim
from cogail_lerobot.envs.simulators import training_env
from cogail_lerobot.evaluation.interactive import play
from cogail_lerobot.evaluation.partners import ScriptedPartner, partner_seeds
from cogail_lerobot.evaluation.replay import ReplayDemos, replay_evaluate
from cogail_lerobot.experts.fetch_quest import ScriptedHuman, demonstrate
from cogail_lerobot.gail.rollout import EpisodeStreams
from cogail_lerobot.gail.trainer import collect_rollout
from cogail_lerobot.policies.loading import load_policy
from cogail_lerobot.viz import rollout as viz_rollout


@pytest.fixture(scope="module")
def policy():
    policy = load_policy(SHIPPED_CHECKPOINT)
    policy.config.unstick_noise = 0.0  # the loops were pinned acting on the mean alone
    return policy


def test_partner_protocol_episodes_are_pinned(policy):
    strategies = np.array([0, 1, 2, 3, 0, 1, 2, 3])
    result = play(policy, ScriptedPartner(strategies, partner_seeds(0, 8)), 8, strategies=strategies)
    assert result.success.tolist() == [True, False, True, True, True, True, True, True]
    assert result.lengths.tolist() == [67, 300, 46, 39, 80, 101, 48, 53]
    assert result.first_pick.tolist() == [
        [27, 45],
        [-1, -1],
        [12, 28],
        [28, 9],
        [32, 56],
        [73, 30],
        [11, 28],
        [33, 14],
    ]
    assert result.robot_diamond.tolist() == [1, -1, 0, 0, 1, 1, 0, 0]


def test_self_play_episodes_are_pinned(policy):
    codes = np.linspace(-0.9, 0.9, 16).reshape(8, 2).astype(np.float32)
    result = play(policy, None, 8, prior_codes=codes)
    assert result.success.tolist() == [True, True, False, True, True, True, True, True]
    assert result.lengths.tolist() == [58, 58, 300, 65, 55, 51, 53, 63]


def test_replay_episodes_are_pinned(policy):
    demos = demonstrate([0, 1, 2, 3], [11, 12, 13, 14])
    replay = ReplayDemos(
        env=training_env(None),
        actions=[d.actions for d in demos],
        seeds=np.array([11, 12, 13, 14]),
        roles=np.array([d.role for d in demos]),
        strategies=np.array([0, 1, 2, 3]),
    )
    result = replay_evaluate(policy, replay)
    assert result.success.tolist() == [False, False, False, True]
    assert result.lengths.tolist() == [45, 51, 42, 38]


def test_rerun_rollouts_are_pinned(policy):
    sim = FetchQuestSim(4)
    human = viz_rollout.ScriptedPartner(ScriptedHuman(np.array([0, 1, 2, 3]), partner_seeds(0, 4)))
    with torch.no_grad():
        episodes = viz_rollout.play_rollouts(policy, sim, human, sim.reset(), seed=0)
    assert [len(e) for e in episodes] == [67, 300, 46, 39]
    assert [e.success for e in episodes] == [True, False, True, True]
    assert sum(float(e.actions.sum()) for e in episodes) == pytest.approx(-16.443174362182617, rel=1e-5)
    assert sum(float(e.z.sum()) for e in episodes) == pytest.approx(-246.8484649658203, rel=1e-5)


def test_training_rollouts_are_pinned(policy):
    streams = EpisodeStreams(
        FetchQuestSim(8), policy.config.history, policy.config.latent_dim, np.random.default_rng(0)
    )
    rollout = collect_rollout(policy, streams, 60, torch.Generator().manual_seed(0))
    assert float(rollout.actions.sum()) == pytest.approx(22.097673416137695, rel=1e-5)
    assert float(rollout.log_probs.sum()) == pytest.approx(1023.538818359375, rel=1e-5)
    assert (int(rollout.success.sum()), int(rollout.truncated.sum())) == (1, 0)
