"""Replay evaluation: the human replays held-out demos open-loop, ψ infers z, the robot plays the mean."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from cogail_lerobot.data.recipes import build_dataset, load_recipe
from cogail_lerobot.data.writer import load_split
from cogail_lerobot.envs.simulators import FETCH_QUEST
from cogail_lerobot.evaluation import commands
from cogail_lerobot.evaluation.replay import load_replay_demos, replay_evaluate, scripted_replay_evaluate
from cogail_lerobot.gail import commands as train_commands

from .conftest import PlannedRobot


@pytest.fixture
def scripted(tmp_path):
    """The tiny scripted recipe (every demo a success): dataset, held-out episodes, their demos."""
    dataset = build_dataset(load_recipe("fetch_quest_tiny"), root=tmp_path / "tiny", progress=False)
    episodes = load_split(tmp_path / "tiny")["heldout"]
    return dataset, episodes, load_replay_demos(dataset, episodes)


def _robot_plan(demos: list[np.ndarray], horizon: int) -> np.ndarray:
    plan = np.zeros((horizon, len(demos), 2), dtype=np.float32)
    for e, demo in enumerate(demos):
        plan[: len(demo), e] = demo[:, 2:]
    return plan


def _with_actions(demos, actions: list[np.ndarray]):
    keep = np.arange(len(actions))
    return dataclasses.replace(
        demos,
        actions=actions,
        seeds=demos.seeds[keep],
        roles=demos.roles[keep],
        strategies=demos.strategies[keep],
    )


def test_demos_load_with_their_env_roles_and_seeds_from_the_dataset(scripted):
    _, episodes, demos = scripted
    assert demos.env is FETCH_QUEST and len(demos) == len(episodes)
    meta = json.loads((scripted[0].root / "meta" / "cogail.json").read_text())["episodes"]
    assert demos.roles.tolist() == [meta[e]["role"] for e in episodes]
    assert demos.seeds.tolist() == [meta[e]["source_id"] for e in episodes]
    assert demos.strategies.tolist() == [meta[e]["strategy"] for e in episodes]


def test_scripted_robot_with_each_demos_own_seed_replays_the_demos_exactly(scripted):
    _, _, demos = scripted
    result = scripted_replay_evaluate(demos, demos.seeds)
    assert result.success.all()
    np.testing.assert_array_equal(result.lengths, [len(d) for d in demos.actions])
    # Other noise seeds change the robot's timing, and the open-loop human cannot wait for it.
    other = scripted_replay_evaluate(demos, demos.seeds + 10**9, hold_steps=300)
    assert not np.array_equal(other.lengths, result.lengths)
    with pytest.raises(ValueError, match="one noise seed per demo"):
        scripted_replay_evaluate(demos, demos.seeds[:1])


def test_robot_that_repeats_the_demo_succeeds_on_every_demo_at_its_last_step(scripted):
    _, _, demos = scripted
    lengths = np.array([len(d) for d in demos.actions])
    robot = PlannedRobot(_robot_plan(demos.actions, lengths.max()))
    result = replay_evaluate(robot, demos)
    assert result.success.all() and result.success_rate == 1.0
    np.testing.assert_array_equal(result.lengths, lengths)
    # ψ read the demo's human action of the current step, for all episodes at once.
    for t in (0, 5):
        np.testing.assert_array_equal(
            robot.seen_human[t].numpy(), np.stack([d[t, :2] for d in demos.actions])
        )


def test_episode_ends_when_its_demo_runs_out_and_an_idle_robot_fails(scripted):
    _, _, demos = scripted
    cut = _with_actions(demos, [demos.actions[0][:-5], *demos.actions[1:]])
    lengths = np.array([len(d) for d in cut.actions])
    result = replay_evaluate(PlannedRobot(_robot_plan(cut.actions, lengths.max())), cut)
    assert result.success.tolist() == [False] + [True] * (len(cut) - 1)
    np.testing.assert_array_equal(result.lengths, lengths)
    idle = replay_evaluate(PlannedRobot(np.zeros((lengths.max(), len(cut), 2), np.float32)), demos)
    assert not idle.success.any()
    np.testing.assert_array_equal(idle.lengths, [len(d) for d in demos.actions])


def test_hold_steps_let_a_late_robot_finish_after_the_demo_ends(scripted):
    _, _, demos = scripted
    # Demos the robot's own move completes (it moves on the last step): a late robot fails them.
    demos = _with_actions(demos, [d for d in demos.actions if np.abs(np.round(d[-1, 2:], 1)).sum() > 0])
    assert len(demos)
    late = 3
    lengths = np.array([len(d) for d in demos.actions])
    plan = np.zeros((lengths.max() + late, len(demos), 2), dtype=np.float32)
    for e, demo in enumerate(demos.actions):  # the robot idles for `late` steps just before its final move
        cut = len(demo) - 1
        plan[:cut, e], plan[cut + late, e] = demo[:cut, 2:], demo[cut, 2:]
    strict = replay_evaluate(PlannedRobot(plan), demos)
    assert not strict.success.any()
    relaxed = replay_evaluate(PlannedRobot(plan), demos, hold_steps=late)
    assert relaxed.success.all()
    np.testing.assert_array_equal(relaxed.lengths, lengths + late)
    with pytest.raises(ValueError, match="hold_steps"):
        replay_evaluate(PlannedRobot(plan), demos, hold_steps=-1)


def test_replay_command_writes_success_rate_and_per_episode_outcomes(tmp_path, capsys, make_tiny_dataset):
    root = make_tiny_dataset(num_train=2, num_heldout=3, steps=12)
    train = [
        "policy=cogail",
        "env=fetch_quest",
        "budget=tiny",
        f"dataset.root={root}",
        "dataset.repo_id=cogail/tiny",
    ]
    assert train_commands.main([*train, f"output_dir={tmp_path / 'run'}", "total_env_steps=400"]) == 0
    checkpoint = tmp_path / "run" / "checkpoints" / "last" / "pretrained_model"
    argv = [
        "replay",
        f"--policy.path={checkpoint}",
        f"--dataset.root={root}",
        "--output_dir",
        str(tmp_path / "ev"),
    ]
    assert commands.main(argv) == 0
    report = json.loads((tmp_path / "ev" / "replay_eval.json").read_text())
    assert report["num_episodes"] == 3 and report["split"] == "heldout"
    assert [e["episode_index"] for e in report["episodes"]] == load_split(root)["heldout"]
    assert report["success_rate"] == np.mean([e["success"] for e in report["episodes"]])
    assert report["env"] == "fetch_quest" and set(report["success_rate_by_role"]) <= {"0", "1"}
    assert all(1 <= e["length"] <= e["demo_length"] for e in report["episodes"])
    for strategy, rate in report["success_rate_by_strategy"].items():
        mine = [e["success"] for e in report["episodes"] if str(e["strategy"]) == strategy]
        assert rate == np.mean(mine)
    assert "replay success" in capsys.readouterr().out
    # --episodes N replays N demos spread over the split: its first and last of three for N = 2.
    assert commands.main([*argv[:-1], str(tmp_path / "ev2"), "--episodes=2"]) == 0
    two = json.loads((tmp_path / "ev2" / "replay_eval.json").read_text())
    heldout = load_split(root)["heldout"]
    assert [e["episode_index"] for e in two["episodes"]] == [heldout[0], heldout[-1]]
    assert commands.main([*argv, "--episodes=-1"]) == 2


def test_replay_command_rejects_a_folder_that_is_not_a_checkpoint(tmp_path, capsys, make_tiny_dataset):
    root = make_tiny_dataset(num_train=1, num_heldout=1)
    assert commands.main(["replay", f"--policy.path={tmp_path}", f"--dataset.root={root}"]) == 2
    assert "not a policy checkpoint" in capsys.readouterr().err
    assert commands.main(["replay", f"--dataset.root={root}"]) == 2
    assert "--policy.path=CKPT (or --robot=scripted)" in capsys.readouterr().err


def test_replay_command_names_a_truncated_weight_file(capsys, make_tiny_dataset, make_checkpoint):
    root, checkpoint = make_tiny_dataset(num_train=1, num_heldout=1), make_checkpoint()
    weights = checkpoint / "model.safetensors"
    weights.write_bytes(weights.read_bytes()[:1000])
    assert commands.main(["replay", f"--policy.path={checkpoint}", f"--dataset.root={root}"]) == 2
    last_line = capsys.readouterr().err.strip().splitlines()[-1]
    assert last_line.startswith(f"cogail eval replay: error: {weights} is damaged")
    assert "pick another checkpoint" in last_line


def test_replay_command_seats_the_scripted_robot_with_unused_noise_seeds(scripted, tmp_path, capsys):
    dataset, episodes, _ = scripted
    argv = [
        "replay",
        "--robot=scripted",
        f"--dataset.root={dataset.root}",
        "--output_dir",
        str(tmp_path / "ev"),
    ]
    assert commands.main(argv) == 0
    report = json.loads((tmp_path / "ev" / "replay_eval.json").read_text())
    assert report["policy"] == "scripted demonstrator" and report["num_episodes"] == len(episodes)
    assert min(report["robot_seeds"]) >= 10**9  # the evaluation partners' block, never a dataset's
    # A seed block that overlaps the dataset's would replay training-time behaviour: refused.
    assert commands.main([*argv[:3], "--partner_seed_base=0"]) == 2
    assert "fall among the seeds" in capsys.readouterr().err
