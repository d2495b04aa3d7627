"""The role-switching robot: which policy acts, switch rules, checkpoints, LeRobot's factories, bad parts.

The parts are built by hand so that every outcome is known: role policy r always plays robot action
ROBOT[r] (and human action HUMAN[r] in self-play), and the detector's answer is the sign of the human's
current dx: role 1 if it is positive, sure of it once |dx| is not tiny; before any step, role 0.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature, PreTrainedConfig
from lerobot.policies.factory import get_policy_class, make_policy, make_pre_post_processors
from lerobot.utils.constants import ACTION, OBS_STATE

from cogail_lerobot.envs.configs import FetchQuestEnvConfig
from cogail_lerobot.lerobot_compat import DamagedCheckpointError
from cogail_lerobot.policies import (
    OBS_HUMAN_ACTION,
    CogailConfig,
    CogailRoleDetectorConfig,
    CogailRoleSwitchConfig,
)
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy
from cogail_lerobot.policies.cogail_role_detector.modeling_cogail_role_detector import (
    CogailRoleDetectorPolicy,
)
from cogail_lerobot.policies.cogail_role_switch.modeling_cogail_role_switch import CogailRoleSwitchPolicy
from cogail_lerobot.role_detection.recipe import assemble_checkpoint

ROBOT = (-0.5, 0.5)
HUMAN = (-0.3, 0.3)
GAIN = 5.0


def features(config, state_dim: int, action_dim: int):
    config.input_features = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(state_dim,))}
    config.output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(action_dim,))}
    return config


def role_policy(
    role: int, state_dim: int = 10, action_dim: int = 4, human: float | None = None
) -> CogailPolicy:
    """A co-policy with a constant mean: human half ``human`` (default HUMAN[role]), robot ROBOT[role]."""
    torch.manual_seed(role)
    policy = CogailPolicy(features(CogailConfig(device="cpu", z_seed=0, history=3), state_dim, action_dim))
    head = policy.model.actor.net[-1]
    with torch.no_grad():
        head.weight.zero_()
        head.bias[: action_dim // 2] = HUMAN[role] if human is None else human
        head.bias[action_dim // 2 :] = ROBOT[role]
    return policy


def sign_detector(state_dim: int = 10, action_dim: int = 4) -> CogailRoleDetectorPolicy:
    """A GRU detector that forgets at every step: p(role 1) = sigmoid(2 GAIN tanh(GAIN * human dx))."""
    stats = {
        ACTION: {"mean": np.zeros(action_dim), "std": np.ones(action_dim)},
        OBS_STATE: {"mean": np.zeros(state_dim), "std": np.ones(state_dim)},
    }
    config = features(CogailRoleDetectorConfig(device="cpu", hidden_dim=4), state_dim, action_dim)
    detector = CogailRoleDetectorPolicy(config, stats)
    rnn, head, hidden = detector.model.rnn, detector.model.head, config.hidden_dim
    with torch.no_grad():
        for parameter in (*rnn.parameters(), *head.parameters()):
            parameter.zero_()
        rnn.bias_ih_l0[hidden : 2 * hidden] = -30.0  # update gate shut: the state is the newest step only
        rnn.weight_ih_l0[2 * hidden, 0] = GAIN
        head.weight[0, 0], head.weight[1, 0] = -GAIN, GAIN
        head.bias[0] = 0.1  # before any step (self-play's first), role 0 is the more likely
    return detector


def switch(**fields) -> CogailRoleSwitchPolicy:
    return CogailRoleSwitchPolicy.assemble(sign_detector(), [role_policy(0), role_policy(1)], **fields)


def step(policy, dx: list[float], state: torch.Tensor | None = None) -> torch.Tensor:
    human = torch.tensor([[d, 0.0] for d in dx])
    state = torch.rand(len(dx), 10) if state is None else state
    return policy.select_action({OBS_STATE: state, OBS_HUMAN_ACTION: human})


def test_select_action_plays_the_robot_half_of_the_detected_roles_policy():
    policy = switch()
    action = step(policy, [1.0, -1.0])
    torch.testing.assert_close(action, torch.tensor([[ROBOT[1]] * 2, [ROBOT[0]] * 2]))
    assert policy.last_roles.tolist() == [1, 0]
    assert policy.last_probabilities[0, 1] > 0.99 and policy.last_probabilities[1, 0] > 0.99


@pytest.mark.parametrize(
    ("rule", "expected"),
    [("follow", [1, 0, 1]), ("commit", [1, 0, 0])],
)
def test_follow_switches_with_the_detector_and_commit_keeps_the_first_sure_role(rule, expected):
    policy = switch(switch_rule=rule, confidence=0.9)
    roles = []
    for dx in (0.01, -1.0, 1.0):  # unsure (p(role 1) ~ 0.62), then sure of role 0, then of role 1
        step(policy, [dx])
        roles.append(policy.last_roles.item())
    assert roles == expected


def test_a_role_switched_to_mid_episode_has_read_every_frame():
    policy = switch(switch_rule="follow")
    frames = [torch.rand(1, 10) for _ in range(4)]
    for frame, dx in zip(frames, (-1.0, -1.0, -1.0, 1.0), strict=True):
        step(policy, [dx], frame)
    late = policy.role_policies[1]
    assert policy.last_roles.item() == 1
    torch.testing.assert_close(torch.cat(list(late._history)), torch.cat(frames[1:]))  # history K = 3


def test_told_roles_override_the_detector_until_reset():
    policy = switch()
    policy.tell_roles(torch.tensor([0, 0]))
    torch.testing.assert_close(step(policy, [1.0, -1.0]), torch.full((2, 2), ROBOT[0]))
    assert policy.last_probabilities[0, 1] > 0.99  # the detector still ran
    policy.reset()
    step(policy, [1.0, -1.0])
    assert policy.last_roles.tolist() == [1, 0]
    with pytest.raises(ValueError, match="Roles must be 0..1"):
        policy.tell_roles(torch.tensor([2]))


def test_self_play_returns_the_joint_action_and_the_detector_reads_the_played_human_half():
    # Role 0's policy plays a human who moves right, which the detector reads as role 1.
    policy = CogailRoleSwitchPolicy.assemble(sign_detector(), [role_policy(0, human=0.3), role_policy(1)])
    first = policy.select_action({OBS_STATE: torch.rand(2, 10)})
    torch.testing.assert_close(first, torch.tensor([[0.3, 0.3, ROBOT[0], ROBOT[0]]] * 2))  # the prior's role
    second = policy.select_action({OBS_STATE: torch.rand(2, 10)})
    torch.testing.assert_close(second, torch.tensor([[HUMAN[1], HUMAN[1], ROBOT[1], ROBOT[1]]] * 2))
    with pytest.raises(ValueError, match="every step of an episode or at none"):
        step(policy, [1.0, 1.0])


def test_checkpoint_holds_the_three_parts_and_loads_with_identical_outputs(tmp_path):
    policy = switch(switch_rule="commit", confidence=0.8)
    policy.save_pretrained(tmp_path / "ckpt")
    assert sorted(p.name for p in (tmp_path / "ckpt").iterdir()) == [
        "config.json",
        "detector",
        "role_0",
        "role_1",
    ]
    config = json.loads((tmp_path / "ckpt" / "config.json").read_text())
    assert (config["type"], config["switch_rule"], config["confidence"]) == (
        "cogail_role_switch",
        "commit",
        0.8,
    )
    loaded = get_policy_class("cogail_role_switch").from_pretrained(tmp_path / "ckpt")
    assert isinstance(loaded.detector, CogailRoleDetectorPolicy) and len(loaded.role_policies) == 2
    state = torch.rand(3, 10)
    for dx in ([0.01, 1.0, -1.0], [1.0, -1.0, 0.02]):
        torch.testing.assert_close(step(loaded, dx, state), step(policy, dx, state))
        assert loaded.last_roles.tolist() == policy.last_roles.tolist()


def test_lerobots_factories_load_an_assembled_checkpoint(tmp_path):
    parts = tmp_path / "parts"
    sign_detector().save_pretrained(parts / "detector")
    for role in (0, 1):
        role_policy(role).save_pretrained(parts / f"role_{role}")
    checkpoint = assemble_checkpoint(
        parts / "detector", [parts / "role_0", parts / "role_1"], tmp_path / "switch"
    )
    assert (checkpoint / "policy_preprocessor.json").is_file()
    config = PreTrainedConfig.from_pretrained(checkpoint)
    config.pretrained_path = checkpoint
    policy = make_policy(config, env_cfg=FetchQuestEnvConfig())
    assert isinstance(policy, CogailRoleSwitchPolicy)
    preprocessor, postprocessor = make_pre_post_processors(config, pretrained_path=str(checkpoint))
    observation = preprocessor({OBS_STATE: torch.rand(1, 10), OBS_HUMAN_ACTION: torch.tensor([[1.0, 0.0]])})
    action = postprocessor(policy.select_action(observation))
    torch.testing.assert_close(action, torch.tensor([[ROBOT[1]] * 2]))


def test_a_fresh_role_switch_cannot_be_built_without_its_parts():
    config = features(CogailRoleSwitchConfig(device="cpu"), 10, 4)
    with pytest.raises(ValueError, match="assembled from trained parts"):
        get_policy_class("cogail_role_switch")(config)


@pytest.mark.parametrize(
    ("parts", "message"),
    [
        (
            lambda: (sign_detector(), [role_policy(0), role_policy(1, state_dim=28)]),
            r"`observation.state`: role policy 1 \('role_1'\) has shape \(28,\), role policy 0",
        ),
        (
            lambda: (sign_detector(action_dim=14), [role_policy(0), role_policy(1)]),
            r"`action`: the detector \('detector'\) has shape \(14,\)",
        ),
        (
            lambda: (sign_detector(), [role_policy(0), role_policy(1), role_policy(1)]),
            "number of roles",
        ),
        (
            lambda: (sign_detector(), [role_policy(0), sign_detector()]),
            "Role policy 1 must be a Co-GAIL policy",
        ),
    ],
)
def test_parts_that_disagree_are_refused_naming_the_mismatch(parts, message):
    detector, role_policies = parts()
    paths = tuple(f"role_{r}" for r in range(len(role_policies)))
    with pytest.raises(ValueError, match=message):
        CogailRoleSwitchPolicy.assemble(detector, role_policies, role_policy_paths=paths)


def test_loading_a_checkpoint_whose_parts_disagree_names_the_mismatch(tmp_path):
    switch().save_pretrained(tmp_path / "ckpt")
    role_policy(1, state_dim=28, action_dim=14).save_pretrained(tmp_path / "ckpt" / "role_1")
    with pytest.raises(ValueError, match=r"disagree on `observation.state`: role policy 1 \('role_1'\)"):
        CogailRoleSwitchPolicy.from_pretrained(tmp_path / "ckpt")


def test_loading_a_checkpoint_without_a_part_names_it(tmp_path):
    switch().save_pretrained(tmp_path / "ckpt")
    for file in (tmp_path / "ckpt" / "detector").iterdir():
        file.unlink()
    with pytest.raises(FileNotFoundError, match="lacks its part 'detector'"):
        CogailRoleSwitchPolicy.from_pretrained(tmp_path / "ckpt")


@pytest.mark.parametrize("part", ["detector", "role_1"])
def test_loading_a_checkpoint_with_a_truncated_part_names_its_file(tmp_path, part):
    switch().save_pretrained(tmp_path / "ckpt")
    weights = tmp_path / "ckpt" / part / "model.safetensors"
    weights.write_bytes(weights.read_bytes()[:-8])
    with pytest.raises(DamagedCheckpointError, match=f"{weights} is damaged"):
        CogailRoleSwitchPolicy.from_pretrained(tmp_path / "ckpt")


def test_config_rejects_bad_fields():
    with pytest.raises(ValueError, match="`switch_rule` must be one of"):
        CogailRoleSwitchConfig(device="cpu", switch_rule="vote")
    with pytest.raises(ValueError, match="`confidence` must lie in"):
        CogailRoleSwitchConfig(device="cpu", confidence=0.3)
    with pytest.raises(ValueError, match="distinct sub-folders"):
        CogailRoleSwitchConfig(device="cpu", role_policy_paths=("detector", "role_1"))


@pytest.mark.slow
def test_lerobot_eval_runs_a_role_switch_checkpoint_in_self_play(tmp_path, lerobot_eval):
    checkpoint = tmp_path / "switch"
    switch().save_pretrained(checkpoint)
    for processor in make_pre_post_processors(switch().config):
        processor.save_pretrained(checkpoint)
    overall = lerobot_eval(
        checkpoint,
        tmp_path / "eval",
        "--env.type=cogail_fetch",
        "--env.episode_length=10",
        "--eval.n_episodes=2",
        "--eval.batch_size=2",
        env={"SDL_VIDEODRIVER": "dummy"},
    )
    assert overall["n_episodes"] == 2 and overall["pc_success"] == 0.0
