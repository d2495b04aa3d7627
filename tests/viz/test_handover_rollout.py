"""``cogail viz rollout --env handover``: self-play, demo replays and the scripted human in the 3D scene."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_STATE, PRETRAINED_MODEL_DIR

from cogail_lerobot.data.metadata import load_metadata
from cogail_lerobot.data.recipes import build_dataset, default_root, load_recipe
from cogail_lerobot.data.writer import open_dataset
from cogail_lerobot.envs.handover.env import HandoverEnv
from cogail_lerobot.envs.handover.state import ACTION_DIM, ACTION_NAMES, STATE_DIM
from cogail_lerobot.envs.handover.task import HUMAN_ARM
from cogail_lerobot.experts.handover import ScriptedArm, episode_style
from cogail_lerobot.policies import CogailConfig
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy
from cogail_lerobot.viz import commands
from cogail_lerobot.viz.recording import Output
from cogail_lerobot.viz.rollout import record_rollouts, run_rollouts
from cogail_lerobot.viz.scene_handover import table_centre, world_poses

HISTORY = 3
STEPS = 10


def _handover_checkpoint(root: Path) -> Path:
    """A randomly initialised co-policy over the handover's 28-D states and 14-D joint actions."""
    config = CogailConfig(device="cpu", z_seed=0, history=HISTORY)
    config.input_features = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(STATE_DIM,))}
    config.output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(ACTION_DIM,))}
    torch.manual_seed(0)
    path = root / PRETRAINED_MODEL_DIR
    CogailPolicy(config).save_pretrained(path)
    return path


def _histories(states: np.ndarray) -> np.ndarray:
    """(T, K*S) zero-padded K-frame histories ending at each of the (T, S) states."""
    padded = np.concatenate([np.zeros((HISTORY - 1, states.shape[1]), states.dtype), states])
    return np.stack([padded[t : t + HISTORY].reshape(-1) for t in range(len(states))])


def test_self_play_acts_with_the_actor_mean_of_the_played_histories_and_records_the_scene(tmp_path, read_rrd):
    ckpt = _handover_checkpoint(tmp_path)
    policy = CogailPolicy.from_pretrained(ckpt)
    episodes = run_rollouts(
        policy, "self", num_episodes=1, seed=3, max_steps=STEPS, env="handover", role=1, hard_reset=False
    )
    (episode,) = episodes
    assert episode.role == 1 and episode.ended_by == "step cap" and not episode.success
    assert episode.states.shape == (STEPS + 1, STATE_DIM) and episode.actions.shape == (STEPS, ACTION_DIM)
    assert np.all(episode.z == episode.z[0]) and np.all(np.abs(episode.z) <= 1)
    obs = torch.from_numpy(_histories(episode.states[:-1]))
    with torch.no_grad():
        mean = policy.model.actor(obs, torch.from_numpy(episode.z))
        psi = policy.model.psi(obs, mean[:, : ACTION_DIM // 2])
    np.testing.assert_allclose(episode.actions, mean.numpy(), atol=1e-5)
    np.testing.assert_allclose(episode.psi, psi.numpy(), atol=1e-5)
    # The arms moved: the states are the simulator's, not the reset state repeated.
    assert not np.allclose(episode.states[0], episode.states[-1])

    out = tmp_path / "direct.rrd"
    record_rollouts(episodes, Output(save=out), "test", {"policy": ckpt}, env="handover")
    rec = read_rrd(out)
    times, hand = rec.points("rollout_0/scene/hands/robot", "Transform3D:translation")
    np.testing.assert_array_equal(times, np.arange(STEPS + 1))
    np.testing.assert_allclose(hand, world_poses(episode.states)["hand"][:, 1], atol=1e-5)
    centre = rec.static("rollout_0/scene/table", "Boxes3D:centers")
    np.testing.assert_allclose(centre[0], table_centre(1), atol=1e-6)


def test_the_command_records_every_rollout_in_the_handover_scene(tmp_path, read_rrd):
    ckpt = _handover_checkpoint(tmp_path)
    out = tmp_path / "cli.rrd"
    argv = ["rollout", "--policy.path", str(ckpt), "--env", "handover", "--episodes", "2"]
    assert commands.main([*argv, "--max_steps", str(STEPS), "--save", str(out)]) == 0
    rec = read_rrd(out)
    for e in range(2):
        scene = f"rollout_{e}/scene"
        for entity in ("hands/human", "hands/robot", "hammer", "table", "bases/human", "bases/robot"):
            assert f"{scene}/{entity}" in rec.entities
        for entity in ("hands/human", "hands/robot", "hammer"):
            times, _ = rec.points(f"{scene}/{entity}", "Transform3D:translation")
            assert len(times) == STEPS + 1
        # Role 0 by default: the table stands on the human's side (-y).
        assert rec.static(f"{scene}/table", "Boxes3D:centers")[0][1] < 0
        actions = np.stack([rec.scalars(f"rollout_{e}/action/{name}")[1] for name in ACTION_NAMES], axis=1)
        assert actions.shape == (STEPS, ACTION_DIM) and np.isfinite(actions).all()
        assert {f"rollout_{e}/latent/z_0", f"rollout_{e}/events"} <= rec.entities
    assert {("3D", "rollout_0/scene"), ("3D", "rollout_1/scene")} <= rec.views


@pytest.fixture(scope="module")
def handover_tiny(tmp_path_factory):
    """The handover_tiny recipe built into a temporary LeRobot home: 2 train and 2 held-out demos."""
    home = tmp_path_factory.mktemp("lerobot_home")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("HF_LEROBOT_HOME", str(home))
        build_dataset(load_recipe("handover_tiny"), progress=False, workers=2)
        return default_root("cogail/handover_tiny")


def test_replay_starts_each_demo_from_its_own_scene_and_replays_its_human_half(
    handover_tiny, tmp_path, read_rrd
):
    ckpt = _handover_checkpoint(tmp_path)
    out = tmp_path / "replay.rrd"
    argv = ["rollout", "--policy.path", str(ckpt), "--env", "handover", "--partner", "replay"]
    argv += ["--dataset.root", str(handover_tiny), "--episode", "2", "3", "--max_steps", str(STEPS)]
    assert commands.main([*argv, "--save", str(out)]) == 0
    rec = read_rrd(out)
    data = open_dataset(handover_tiny).hf_dataset.with_format("numpy")[:]
    records = load_metadata(handover_tiny).records
    for e, demo_index in enumerate((2, 3)):
        p, rows = f"rollout_{e}", data["episode_index"] == demo_index
        demo_states, demo_actions = data[OBS_STATE][rows], data[ACTION][rows]
        role, strategy = records[demo_index].role, records[demo_index].strategy
        # The first scene is the demo's: same hands and hammer as its first recorded state.
        first = world_poses(demo_states[:1])
        expected = {"hands/human": first["hand"][0, 0], "hands/robot": first["hand"][0, 1]}
        expected["hammer"] = first["handle"][0].mean(axis=0)  # both agents see the one handle
        for entity, position in expected.items():
            times, positions = rec.points(f"{p}/scene/{entity}", "Transform3D:translation")
            assert len(times) == STEPS + 1
            np.testing.assert_allclose(positions[0], position, atol=1e-4)
        actions = np.stack([rec.scalars(f"{p}/action/{name}")[1] for name in ACTION_NAMES], axis=1)
        np.testing.assert_allclose(actions[:, :7], demo_actions[:STEPS, :7], atol=1e-6)
        assert np.isfinite(actions[:, 7:]).all()
        z = np.stack([rec.scalars(f"{p}/latent/z_{i}")[1] for i in range(2)], axis=1)
        np.testing.assert_array_equal(
            z, np.stack([rec.scalars(f"{p}/latent/psi_{i}")[1] for i in range(2)], 1)
        )
        assert np.all(rec.scalars(f"{p}/partner/strategy")[1] == strategy)
        np.testing.assert_allclose(rec.static(f"{p}/scene/table", "Boxes3D:centers")[0], table_centre(role))
        assert f"{p}/scene/handover_point" in rec.entities
        info = rec.static(f"{p}/info", "TextDocument:text")[0]
        assert f"| replayed demo | {demo_index} |" in info and f"role {role})" in info
    assert {records[2].role, records[3].role} == {0, 1}


def test_scripted_partner_plays_the_scripted_human_arm_in_the_scene_of_its_seed(tmp_path, read_rrd):
    ckpt = _handover_checkpoint(tmp_path)
    out = tmp_path / "scripted.rrd"
    argv = [
        "rollout",
        "--policy.path",
        str(ckpt),
        "--env",
        "handover",
        "--partner",
        "scripted",
        "--role",
        "1",
    ]
    argv += ["--episodes", "2", "--strategy", "2", "--seed", "5", "--max_steps", str(STEPS)]
    assert commands.main([*argv, "--save", str(out)]) == 0
    rec = read_rrd(out)
    env = HandoverEnv()
    try:
        for e in range(2):
            p = f"rollout_{e}"
            actions = np.stack([rec.scalars(f"{p}/action/{name}")[1] for name in ACTION_NAMES], axis=1)
            assert actions.shape == (STEPS, ACTION_DIM)
            # Episode e is the demonstrator's scene and human of seed 5 + e: the scripted arm of that
            # seed, stepped through the recorded joint actions, chooses the recorded human half.
            obs, _ = env.reset(seed=5 + e, options={"role": 1})
            _, hand = rec.points(f"{p}/scene/hands/human", "Transform3D:translation")
            np.testing.assert_allclose(hand[0], world_poses(obs["agent_pos"][None])["hand"][0, 0], atol=1e-5)
            human = ScriptedArm(env.sim, HUMAN_ARM, 2, *episode_style(5 + e))
            for t, action in enumerate(actions.astype(np.float32)):
                np.testing.assert_allclose(human.act(t), action[:7], atol=1e-6)
                env.step(action)
            assert np.abs(actions[:, :7]).max() > 0.05
            assert np.all(rec.scalars(f"{p}/partner/strategy")[1] == 2)
            info = rec.static(f"{p}/info", "TextDocument:text")[0]
            assert f"| partner seed | {5 + e} |" in info and "| giver | robot (role 1) |" in info
            assert f"{p}/scene/handover_point" in rec.entities
    finally:
        env.close()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--partner", "scripted", "--strategy", "4"], "Unknown handover strategies [4]"),
        (["--role", "2"], "invalid choice"),
        (["--partner", "replay", "--role", "1"], "--role is each replayed demo's own"),
    ],
)
def test_handover_options_it_cannot_honour_are_refused(tmp_path, capsys, extra, message):
    ckpt = _handover_checkpoint(tmp_path)
    argv = [
        "rollout",
        "--policy.path",
        str(ckpt),
        "--env",
        "handover",
        *extra,
        "--save",
        str(tmp_path / "x.rrd"),
    ]
    assert commands.main(argv) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x.rrd").exists()


def test_a_fetch_quest_checkpoint_is_refused_in_the_handover(make_checkpoint, tmp_path, capsys):
    out = tmp_path / "x.rrd"
    argv = ["rollout", "--policy.path", str(make_checkpoint()), "--env", "handover", "--save", str(out)]
    assert commands.main(argv) == 2
    err = capsys.readouterr().err
    assert "10-D states" in err and "28-D states" in err and "--env" in err
    assert not out.exists()


def test_replaying_a_fetch_quest_dataset_in_the_handover_is_refused(make_tiny_dataset, tmp_path, capsys):
    argv = ["rollout", "--policy.path", str(_handover_checkpoint(tmp_path)), "--env", "handover"]
    argv += [
        "--partner",
        "replay",
        "--dataset.root",
        str(make_tiny_dataset()),
        "--save",
        str(tmp_path / "x.rrd"),
    ]
    assert commands.main(argv) == 2
    assert "holds fetch_quest episodes, but the rollouts run in --env handover" in capsys.readouterr().err


def test_role_is_refused_outside_the_handover(make_checkpoint, tmp_path, capsys):
    argv = [
        "rollout",
        "--policy.path",
        str(make_checkpoint()),
        "--role",
        "1",
        "--save",
        str(tmp_path / "x.rrd"),
    ]
    assert commands.main(argv) == 2
    assert "--role" in capsys.readouterr().err
