"""The interactive protocols in the robosuite handover: the scripted robot as a seat, every episode's
scene drawn from its partner's seed in its role, the partner and strategy-switch commands end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature

from cogail_lerobot.data.metadata import load_split
from cogail_lerobot.data.writer import open_dataset
from cogail_lerobot.envs.handover.state import ACTION_DIM, STATE_DIM
from cogail_lerobot.envs.simulators import HANDOVER
from cogail_lerobot.evaluation import interactive, protocols
from cogail_lerobot.evaluation.interactive import HANDOVER_FAILURE_CAUSES, play
from cogail_lerobot.evaluation.partners import ScriptedPartner
from cogail_lerobot.evaluation.replay import load_replay_demos, scripted_replay_evaluate
from cogail_lerobot.experts import handover
from cogail_lerobot.policies import CogailConfig
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy
from cogail_lerobot.rollouts.seats import ScriptedRobotSeat

HANDOVER_SIZES = (STATE_DIM, ACTION_DIM)


@pytest.fixture(scope="module")
def demos(handover_tiny_root):
    """The tiny dataset's held-out demos: strategy 3, one per role, each with its scene's seed."""
    return load_replay_demos(open_dataset(handover_tiny_root), load_split(handover_tiny_root)["heldout"])


def test_the_scripted_robot_replaying_beside_a_demos_human_with_the_demos_seed_reproduces_it(demos):
    result = scripted_replay_evaluate(demos, demos.seeds)
    assert result.success.all()
    assert result.lengths.tolist() == [len(a) for a in demos.actions]


def test_the_scripted_pair_seated_in_the_engine_plays_the_demonstrators_episode(demos):
    # Scene, human and robot all drawn from the demo's seed in its role: the demonstration itself.
    human = ScriptedPartner(demos.strategies, demos.seeds, HANDOVER)
    robot = ScriptedRobotSeat.of(HANDOVER, demos.strategies, demos.seeds)
    result = play(robot, human, len(demos), env=HANDOVER, scene_seeds=demos.seeds, roles=demos.roles)
    assert result.success.all() and result.failures.tolist() == ["", ""]
    assert result.lengths.tolist() == [len(a) for a in demos.actions]
    assert result.played_strategy is None and result.robot_diamond is None


def test_a_scripted_handover_agent_switches_only_while_the_handover_point_is_open():
    class Arm:
        def __init__(self, open_: bool):
            self.open, self.targets = open_, []

        def retarget(self, strategy: int) -> None:
            self.targets.append(strategy)

    agent = handover.ScriptedHuman([0, 0, 0, 0], [1, 2, 3, 4])
    arms = [None, Arm(True), Arm(False), Arm(True)]
    agent._arms = list(arms)
    agent.set_strategy(np.array([True, True, True, False]), np.array([2, 2, 2, 2]))
    # Not started yet, or still open: switched (and re-aimed); committed to its point, or not asked: kept.
    assert agent.strategies.tolist() == [2, 2, 0, 0]
    assert [arm.targets for arm in arms[1:]] == [[2], [], []]


def test_partner_protocol_runs_the_scripted_robot_in_the_handover_in_both_roles(handover_tiny_root, tmp_path):
    out = tmp_path / "partner"
    argv = ["partner", "--robot=scripted", f"--dataset.root={handover_tiny_root}", "--strategies", "3"]
    argv += ["--episodes", "2", "--max_steps", "30", "--output_dir", str(out)]
    assert protocols.main(argv) == 0
    results = json.loads((out / "results.json").read_text())
    assert (results["env"], results["robot"], results["strategy_roles"]) == ("handover", "scripted", None)
    (robot,) = results["policies"]
    assert robot["type"] == "scripted" and "skipped" in robot["diversity"]
    for kind in ("bc", "scripted"):
        partner = robot["partners"][kind]
        assert {r: s["episodes"] for r, s in partner["role"].items()} == {"0": 1, "1": 1}
        # 30 steps are far too few for a handover: every episode runs out of time.
        assert partner["all"]["failures"] == {"time_ran_out": 2} and partner["played"] == {}
        assert set(partner["all"]["failures"]) <= set(HANDOVER_FAILURE_CAUSES)
    assert "who gives" in (out / "report.md").read_text()


def test_partner_and_strategy_switch_protocols_play_a_handover_checkpoint(
    handover_tiny_root, make_checkpoint, tmp_path
):
    checkpoint = make_checkpoint(sizes=HANDOVER_SIZES)
    common = [f"--policy.path={checkpoint}", f"--dataset.root={handover_tiny_root}", "--episodes", "2"]
    assert (
        protocols.main(
            [
                "partner",
                *common,
                "--strategies",
                "3",
                "--max_steps",
                "12",
                "--output_dir",
                str(tmp_path / "p"),
            ]
        )
        == 0
    )
    results = json.loads((tmp_path / "p" / "results.json").read_text())
    policy = results["policies"][0]
    assert policy["selfplay"]["episodes"] == 2 and policy["partners"]["scripted"]["all"]["episodes"] == 2
    assert all(
        "--env handover --role" in e["command"]
        for e in sum(policy["partners"]["scripted"]["examples"].values(), [])
    )

    argv = ["strategy-switch", *common, "--pairs", "3:0", "--switch.step", "4", "--max_steps", "12"]
    assert protocols.main([*argv, "--output_dir", str(tmp_path / "s")]) == 0
    switch = json.loads((tmp_path / "s" / "results.json").read_text())
    overall = switch["policies"][0]["overall"]
    # Asked at step 4, long before the giver offers the hammer: every scripted partner switches then.
    assert (overall["asked"], overall["switched"], overall["mean_switch_step"]) == (2, 2, 4.0)
    assert switch["switch"] == {"step": 4, "event": None} and switch["env"] == "handover"


def test_strategy_switch_on_the_handover_defaults_to_the_first_grasp(handover_tiny_root, tmp_path):
    argv = ["strategy-switch", "--robot=scripted", f"--dataset.root={handover_tiny_root}", "--pairs", "3:0"]
    argv += ["--episodes", "2", "--max_steps", "90", "--output_dir", str(tmp_path / "s")]
    assert protocols.main(argv) == 0
    results = json.loads((tmp_path / "s" / "results.json").read_text())
    assert results["switch"] == {"step": None, "event": "first_grasp"}
    overall = results["policies"][0]["overall"]
    assert overall["asked"] == 2 and 0 < overall["mean_switch_step"] < 90


def test_a_switch_event_of_the_other_env_is_refused(handover_tiny_root, tmp_path, capsys):
    argv = ["strategy-switch", "--robot=scripted", f"--dataset.root={handover_tiny_root}"]
    argv += ["--switch.event", "first_door", "--output_dir", str(tmp_path / "s")]
    assert protocols.main(argv) == 2
    assert "first_door is fetch_quest's" in capsys.readouterr().err


@pytest.mark.slow
def test_handover_self_play_runs_one_worker_per_core_at_a_time(monkeypatch):
    torch.manual_seed(0)
    config = CogailConfig(device="cpu")
    config.input_features = {"observation.state": PolicyFeature(type=FeatureType.STATE, shape=(STATE_DIM,))}
    config.output_features = {"action": PolicyFeature(type=FeatureType.ACTION, shape=(ACTION_DIM,))}
    policy = CogailPolicy(config)
    opened, open_simulator = [], interactive.open_simulator

    def counting(env, env_cfg, num_envs, *args):
        opened.append(num_envs)
        return open_simulator(env, env_cfg, num_envs, *args)

    monkeypatch.setattr(interactive, "open_simulator", counting)
    codes = np.array([[-0.5, 0.5], [0.9, -0.2]], dtype=np.float32)
    episodes = {"env": HANDOVER, "scene_seeds": np.array([5, 6]), "roles": np.array([0, 1])}
    results = []
    for cores in (8, 1):
        monkeypatch.setattr("os.cpu_count", lambda cores=cores: cores)
        results.append(play(policy, None, 2, codes, max_steps=4, record_codes=True, **episodes))
    assert opened == [2, 1, 1]
    whole, batched = results
    for name in ("success", "lengths", "failures"):
        np.testing.assert_array_equal(getattr(batched, name), getattr(whole, name))
    np.testing.assert_allclose(batched.codes, whole.codes)
    assert batched.codes.shape == (4, 2, 2)


def _handover_role_switch(seed: int = 0):
    """An untrained role switch over two untrained handover co-policies (the protocol only needs players)."""
    from lerobot.utils.constants import ACTION, OBS_STATE

    from cogail_lerobot.policies import CogailAlpha1Config, CogailRoleDetectorConfig
    from cogail_lerobot.policies.cogail_alpha1.modeling_cogail_alpha1 import CogailAlpha1Policy
    from cogail_lerobot.policies.cogail_role_detector.modeling_cogail_role_detector import (
        CogailRoleDetectorPolicy,
    )
    from cogail_lerobot.policies.cogail_role_switch.modeling_cogail_role_switch import CogailRoleSwitchPolicy

    features = {
        "input_features": {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(STATE_DIM,))},
        "output_features": {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(ACTION_DIM,))},
    }
    torch.manual_seed(seed)
    stats = {
        key: {"mean": np.zeros(feature.shape, np.float32), "std": np.ones(feature.shape, np.float32)}
        for key, feature in {**features["input_features"], **features["output_features"]}.items()
    }
    detector_config = CogailRoleDetectorConfig(device="cpu", **features)
    detector = CogailRoleDetectorPolicy(detector_config, dataset_stats=stats)
    roles = [CogailAlpha1Policy(CogailAlpha1Config(device="cpu", z_seed=0, **features)) for _ in range(2)]
    return CogailRoleSwitchPolicy.assemble(detector, roles)


def test_the_role_switch_with_the_scripted_handover_human_plays_each_scene_in_its_role(demos, monkeypatch):
    from cogail_lerobot.role_detection.evaluate import play_role_switch

    joints = []
    run_episodes = interactive.run_episodes

    def recording(*args, recorders=(), **kwargs):
        joints.append([])

        class Joint:
            def record(self, step) -> None:
                joints[-1].append(step.joint.copy())

        return run_episodes(*args, recorders=[*recorders, Joint()], **kwargs)

    monkeypatch.setattr(interactive, "run_episodes", recording)
    policy = _handover_role_switch()
    config = interactive.EnvConfig.get_choice_class(HANDOVER.env_type)(episode_length=8)
    strategies, seeds, roles = np.array([3, 3]), np.array([10**9, 10**9 + 1]), np.array([0, 1])
    for role in (0, 1):
        human = ScriptedPartner(strategies, seeds, HANDOVER)
        scenes = {"env": HANDOVER, "scene_seeds": seeds, "roles": roles, "env_config": config}
        reference = play(policy.role_policies[role], human, 2, **scenes)
        told = play_role_switch(policy, strategies, roles, seeds, np.full(2, role), HANDOVER, config)
        # Told a role, the switch plays exactly as that role's policy: same scenes, same joint actions.
        np.testing.assert_allclose(np.stack(joints[-1]), np.stack(joints[-2]), atol=1e-6)
        assert told.result.lengths.tolist() == reference.lengths.tolist() == [8, 8]
        assert (told.acting_roles == role).all() and told.result.roles.tolist() == [0, 1]
    # The two role policies differ, so the robot's half of the two told runs does too.
    robot_half = [np.stack(joints[i])[:, :, ACTION_DIM // 2 :] for i in (0, 2)]
    assert not np.allclose(*robot_half)
    switch = play_role_switch(policy, strategies, roles, seeds, None, HANDOVER, config)
    assert set(np.unique(switch.acting_roles)) <= {0, 1}


def test_the_role_switch_scripted_episodes_alternate_roles_in_the_handover(demos, handover_tiny_root):
    from cogail_lerobot.role_detection.evaluate import Partner, _scripted_episodes

    strategies, roles, seeds = _scripted_episodes(demos, handover_tiny_root, Partner("scripted", 4, None))
    assert strategies.tolist() == [3] * 4 and roles.tolist() == [0, 1, 0, 1]
    assert len(set(seeds.tolist())) == 4
