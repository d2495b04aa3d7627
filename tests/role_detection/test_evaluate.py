"""Fig. 10's core: the role switch, the upper bound and fixed roles, replayed or with the scripted human."""

from __future__ import annotations

import numpy as np
import pytest

from cogail_lerobot.data.metadata import load_metadata, load_split
from cogail_lerobot.data.writer import open_dataset
from cogail_lerobot.envs.fetch_quest.simulator import FetchQuestSim
from cogail_lerobot.evaluation.interactive import play
from cogail_lerobot.evaluation.partners import ScriptedPartner
from cogail_lerobot.evaluation.replay import ReplayResult, load_replay_demos, replay_evaluate
from cogail_lerobot.policies.cogail_role_switch.modeling_cogail_role_switch import CogailRoleSwitchPolicy
from cogail_lerobot.role_detection.evaluate import (
    RoleSwitchReplay,
    evaluate_role_switch,
    play_role_switch,
    replay_role_switch,
)


@pytest.fixture
def recorded_steps(monkeypatch):
    """Every joint action array the Fetch-Quest simulator steps with, in order."""
    calls = []
    step = FetchQuestSim.step

    def recording(self, actions):
        calls.append(np.array(actions))
        return step(self, actions)

    monkeypatch.setattr(FetchQuestSim, "step", recording)
    return calls


def test_a_told_role_replays_exactly_as_the_replay_evaluation_of_that_roles_policy(
    tiny_recipe, recorded_steps
):
    run, root = tiny_recipe
    policy = CogailRoleSwitchPolicy.from_pretrained(run / "pretrained_model")
    demos = load_replay_demos(open_dataset(root), load_split(root)["heldout"])
    for role in (0, 1):
        recorded_steps.clear()
        reference = replay_evaluate(policy.role_policies[role], demos)
        expected = list(recorded_steps)
        recorded_steps.clear()
        told = replay_role_switch(policy, demos, told_roles=np.full(len(demos), role))
        assert len(recorded_steps) == len(expected)
        for ours, theirs in zip(recorded_steps, expected, strict=True):
            np.testing.assert_array_equal(ours, theirs)
        np.testing.assert_array_equal(told.result.success, reference.success)
        np.testing.assert_array_equal(told.result.lengths, reference.lengths)
        assert ((told.acting_roles == role) | (told.acting_roles == -1)).all()


def test_evaluate_reports_the_three_robots_and_the_detector(tiny_recipe):
    run, root = tiny_recipe
    report = evaluate_role_switch(run / "pretrained_model", root, switch_rule="commit", confidence=0.7)
    heldout = load_split(root)["heldout"]
    assert report["num_episodes"] == len(heldout) and report["roles"] == {"0": 2, "1": 2}
    assert (report["switch_rule"], report["confidence"]) == ("commit", 0.7)
    assert set(report["fixed_role"]) == {"0", "1"}
    upper = report["upper_bound"]
    assert upper["acting_role_accuracy"] == 1.0 and upper["mean_switches"] == 0.0
    for r, fixed in report["fixed_role"].items():  # a fixed robot is right exactly on its own role's demos
        assert fixed["final_role_accuracy"] == report["roles"][r] / len(heldout)
    assert 0.0 <= report["role_switch"]["success_rate"] <= 1.0
    assert len(report["detector"]["accuracy_by_prefix"]) >= 1
    assert [e["episode_index"] for e in report["episodes"]] == heldout


def test_a_told_role_with_the_scripted_human_plays_as_that_roles_policy_does(tiny_recipe, recorded_steps):
    run, _ = tiny_recipe
    policy = CogailRoleSwitchPolicy.from_pretrained(run / "pretrained_model")
    strategies, seeds = np.array([0, 1, 2, 3]), np.arange(10**9, 10**9 + 4)
    roles = strategies % 2
    for role in (0, 1):
        recorded_steps.clear()
        reference = play(policy.role_policies[role], ScriptedPartner(strategies, seeds), len(strategies))
        expected = list(recorded_steps)
        recorded_steps.clear()
        told = play_role_switch(policy, strategies, roles, seeds, told_roles=np.full(4, role))
        assert len(recorded_steps) == len(expected)
        for ours, theirs in zip(recorded_steps, expected, strict=True):
            np.testing.assert_allclose(ours, theirs, atol=1e-6)
        np.testing.assert_array_equal(told.result.success, reference.success)
        assert ((told.acting_roles == role) | (told.acting_roles == -1)).all()
        assert (told.acting_roles[0] == role).all() and told.result.roles.tolist() == roles.tolist()


def test_evaluate_with_the_scripted_human_reads_each_strategys_role_from_the_split(tiny_recipe):
    run, root = tiny_recipe
    report = evaluate_role_switch(run / "pretrained_model", root, partner="scripted", episodes_per_strategy=2)
    assert report["partner"] == "scripted"
    records = load_metadata(root).records
    role_of = {records[e].strategy: records[e].role for e in load_split(root)["heldout"]}
    assert [(e["strategy"], e["role"]) for e in report["episodes"]] == [
        (s, role_of[s]) for s in sorted(role_of) for _ in range(2)
    ]
    assert report["upper_bound"]["acting_role_accuracy"] == 1.0
    assert report["upper_bound"]["num_episodes"] == report["num_episodes"] == 2 * len(role_of)
    for robot in ("role_switch", "upper_bound"):
        won = {s: [e[robot] for e in report["episodes"] if e["strategy"] == s] for s in role_of}
        assert report[robot]["success_rate_by_strategy"] == {str(s): np.mean(won[s]) for s in sorted(role_of)}
    with pytest.raises(ValueError, match="partner must be one of"):
        evaluate_role_switch(run / "pretrained_model", root, partner="bc")


def test_summary_tracks_the_acting_role_against_the_true_one():
    acting = np.array([[1, 0, 0], [0, 0, 0], [0, 1, -1], [0, 1, -1]])  # (T, E); episode 2 ends after 2 steps
    result = ReplayResult(
        success=np.array([True, False, True]),
        lengths=np.array([4, 4, 2]),
        demo_lengths=np.array([4, 4, 2]),
        roles=np.array([0, 1, 0]),
        strategies=np.array([2, 3, 3]),
    )
    summary = RoleSwitchReplay(result, acting).summary()
    assert summary["success_rate"] == pytest.approx(2 / 3)
    assert summary["success_rate_by_role"] == {"0": 1.0, "1": 0.0}
    assert summary["success_rate_by_strategy"] == {"2": 1.0, "3": 0.5}
    # Episode 0 is right from step 2, episode 1 from step 3, episode 2 from step 1 (held after its end).
    assert summary["mean_decision_step"] == pytest.approx(2.0)
    assert summary["final_role_accuracy"] == 1.0
    assert summary["acting_role_accuracy"] == pytest.approx(9 / 12)
    assert summary["mean_switches"] == pytest.approx(2 / 3)
