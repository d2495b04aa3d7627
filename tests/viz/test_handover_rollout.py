"""``cogail viz rollout --env handover``: robosuite self-play recorded in the handover's 3D scene."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_STATE, PRETRAINED_MODEL_DIR

from cogail_lerobot.envs.handover.state import ACTION_DIM, ACTION_NAMES, STATE_DIM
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


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--partner", "replay"], "not available for --env handover"),
        (["--role", "2"], "invalid choice"),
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
