"""``cogail viz rollout``: live rollouts recorded frame by frame, checked against the simulator and nets."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from lerobot.utils.constants import ACTION, TRAINING_STATE_DIR
from safetensors.torch import save_model

from cogail_lerobot.data.writer import open_dataset
from cogail_lerobot.envs.fetch_quest.layout import ACTION_NAMES, MAX_STEPS
from cogail_lerobot.envs.fetch_quest.simulator import FetchQuestSim
from cogail_lerobot.experts.fetch_quest import ScriptedHuman
from cogail_lerobot.gail.checkpoint import DISCRIMINATOR_FILE
from cogail_lerobot.gail.discriminator import Discriminator
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy
from cogail_lerobot.policies.ma_gail.configuration_ma_gail import MaGailConfig
from cogail_lerobot.viz import commands
from cogail_lerobot.viz.rollout import discriminator_config, find_discriminator, load_discriminator
from cogail_lerobot.viz.scene_fetch import agent_cells

HISTORY = 3


def _rollout(ckpt, out, *extra: str) -> int:
    return commands.main(["rollout", "--policy.path", str(ckpt), *extra, "--save", str(out)])


def _histories(states: np.ndarray, history: int = HISTORY) -> np.ndarray:
    """(T, K*S) zero-padded histories ending at each frame, built frame by frame."""
    rows = []
    for t in range(len(states)):
        window = np.zeros((history, states.shape[1]), np.float32)
        recent = states[max(0, t - history + 1) : t + 1]
        window[history - len(recent) :] = recent
        rows.append(window.reshape(-1))
    return np.stack(rows)


def _scene_states(rec, prefix: str) -> tuple[np.ndarray, np.ndarray]:
    """Agent positions in cells per scene frame, and the actions of each step, from a recording."""
    _, human = rec.points(f"{prefix}/scene/agents/human", "Points2D:positions")
    _, robot = rec.points(f"{prefix}/scene/agents/robot", "Points2D:positions")
    actions = np.stack([rec.scalars(f"{prefix}/action/{name}")[1] for name in ACTION_NAMES], axis=1)
    return np.stack([human, robot], axis=1) - 0.5, actions


def test_self_play_records_a_fixed_z_psis_estimate_and_a_trajectory_the_simulator_reproduces(
    make_checkpoint, read_rrd, tmp_path
):
    ckpt = make_checkpoint(history=HISTORY)
    out = tmp_path / "self.rrd"
    assert _rollout(ckpt, out, "--episodes", "2", "--seed", "5") == 0
    rec = read_rrd(out)
    policy = CogailPolicy.from_pretrained(ckpt)

    codes = []
    for e in range(2):
        p = f"rollout_{e}"
        agents, actions = _scene_states(rec, p)
        # An untrained policy never wins: every episode runs to the cap, one scene frame more than steps.
        assert (len(agents), len(actions)) == (MAX_STEPS + 1, MAX_STEPS)
        sim = FetchQuestSim(1)
        replayed = [agent_cells(sim.states())[0]]
        for action in actions.astype(np.float32):
            replayed.append(agent_cells(sim.step(action[None]).final_states)[0])
        np.testing.assert_allclose(agents, np.stack(replayed), atol=1e-5)

        z = np.stack([rec.scalars(f"{p}/latent/z_{i}")[1] for i in range(2)], axis=1)
        psi = np.stack([rec.scalars(f"{p}/latent/psi_{i}")[1] for i in range(2)], axis=1)
        assert np.all(z == z[0]) and np.all(np.abs(z[0]) <= 1)
        codes.append(z[0])

        # Rebuild the states the nets saw from the recorded actions and check both nets' outputs.
        sim, states = FetchQuestSim(1), []
        for action in actions.astype(np.float32):
            states.append(sim.states()[0])
            sim.step(action[None])
        obs = torch.from_numpy(_histories(np.stack(states)))
        z_t = torch.from_numpy(z.astype(np.float32))
        with torch.no_grad():
            mean = policy.model.actor(obs, z_t)
            estimate = policy.model.psi(obs, mean[:, :2])
        np.testing.assert_allclose(actions, mean.numpy(), atol=1e-5)
        np.testing.assert_allclose(psi, estimate.numpy(), atol=1e-5)
        info = rec.static(f"{p}/info", "TextDocument:text")[0]
        assert "| partner | self |" in info and "| ended by | step cap |" in info
        assert "| discriminator | none found" in info
        assert not any(entity.startswith(f"{p}/reward") for entity in rec.entities)
    assert not np.allclose(codes[0], codes[1])
    assert ("2D", "rollout_1/scene") in rec.views and ("TimeSeries", "rollout_1/latent") in rec.views


def test_replay_plays_the_demos_human_half_and_psi_infers_z_every_step(
    make_tiny_dataset, make_checkpoint, read_rrd, tmp_path
):
    root = make_tiny_dataset(num_train=2, num_heldout=3)
    ckpt = make_checkpoint(history=HISTORY)
    out = tmp_path / "replay.rrd"
    assert _rollout(ckpt, out, "--partner", "replay", "--dataset.root", str(root), "--episodes", "2") == 0
    rec = read_rrd(out)
    data = open_dataset(root).hf_dataset.with_format("numpy")[:]

    assert {e.split("/")[0] for e in rec.entities if e.startswith("rollout_")} == {"rollout_0", "rollout_1"}
    for e, demo_index in enumerate((2, 3)):
        p = f"rollout_{e}"
        demo = data[ACTION][data["episode_index"] == demo_index]
        agents, actions = _scene_states(rec, p)
        # Random demos never succeed: each replay lasts exactly as long as its demo.
        assert (len(agents), len(actions)) == (len(demo) + 1, len(demo))
        np.testing.assert_allclose(actions[:, :2], demo[:, :2], atol=1e-6)
        z = np.stack([rec.scalars(f"{p}/latent/z_{i}")[1] for i in range(2)], axis=1)
        psi = np.stack([rec.scalars(f"{p}/latent/psi_{i}")[1] for i in range(2)], axis=1)
        np.testing.assert_array_equal(z, psi)
        assert len(np.unique(z, axis=0)) > 1
        info = rec.static(f"{p}/info", "TextDocument:text")[0]
        assert f"| replayed demo | {demo_index} |" in info and "| ended by | demo ended |" in info
        assert rec.column(f"{p}/events", "TextLog:text")[1] == [["episode ends: demo ended"]]


def test_the_discriminator_saved_with_a_gail_checkpoint_gives_the_reward_stream(
    make_tiny_dataset, make_checkpoint, read_rrd, tmp_path
):
    root = make_tiny_dataset(num_train=1, num_heldout=1)
    ckpt = make_checkpoint(history=HISTORY, name="train/checkpoints/000002")
    torch.manual_seed(3)
    disc = Discriminator(HISTORY * 10, 4, hidden=16)
    (ckpt.parent / TRAINING_STATE_DIR).mkdir()
    save_model(disc, str(ckpt.parent / TRAINING_STATE_DIR / DISCRIMINATOR_FILE))
    out = tmp_path / "reward.rrd"
    assert _rollout(ckpt, out, "--partner", "replay", "--dataset.root", str(root)) == 0
    rec = read_rrd(out)

    _, reward = rec.scalars("rollout_0/reward/discriminator_logit")
    _, actions = _scene_states(rec, "rollout_0")
    sim, states = FetchQuestSim(1), []
    for action in actions.astype(np.float32):
        states.append(sim.states()[0])
        sim.step(action[None])
    with torch.no_grad():
        expected = disc(
            torch.from_numpy(_histories(np.stack(states))), torch.from_numpy(actions.astype(np.float32))
        )
    np.testing.assert_allclose(reward, expected.numpy(), atol=1e-5)
    assert DISCRIMINATOR_FILE in rec.static("rollout_0/info", "TextDocument:text")[0]


def test_a_discriminator_of_another_shape_is_refused(make_checkpoint, tmp_path, capsys):
    ckpt = make_checkpoint(history=HISTORY)
    path = tmp_path / "disc.safetensors"
    save_model(Discriminator(7, 4), str(path))
    assert _rollout(ckpt, tmp_path / "x.rrd", "--discriminator", str(path)) == 2
    assert "not a discriminator for this policy" in capsys.readouterr().err
    assert not (tmp_path / "x.rrd").exists()


def test_a_policy_without_latent_code_rolls_out_without_latent_series(make_checkpoint, read_rrd, tmp_path):
    ckpt = make_checkpoint(MaGailConfig, history=HISTORY, lambda_a=0.0)
    out = tmp_path / "ma_gail.rrd"
    assert _rollout(ckpt, out, "--episodes", "1") == 0
    rec = read_rrd(out)
    assert "rollout_0/action/robot_drow" in rec.entities
    assert not any("/latent/" in entity for entity in rec.entities)


def test_scripted_partner_plays_the_scripted_human_closed_loop_and_psi_infers_z_from_it(
    make_checkpoint, read_rrd, tmp_path
):
    ckpt = make_checkpoint(history=HISTORY)
    out = tmp_path / "scripted.rrd"
    argv = [
        "--partner",
        "scripted",
        "--episodes",
        "3",
        "--seed",
        "7",
        "--strategy",
        "1",
        "2",
        "--max_steps",
        "60",
    ]
    assert _rollout(ckpt, out, *argv) == 0
    rec = read_rrd(out)
    policy = CogailPolicy.from_pretrained(ckpt)

    for e, strategy in enumerate((1, 2, 1)):
        p = f"rollout_{e}"
        agents, actions = _scene_states(rec, p)
        assert (len(agents), len(actions)) == (61, 60)
        # The recorded human half is what the scripted human (strategy, seed 7 + e) chooses in the states
        # the recorded joint actions lead to, step after step.
        human, sim, states = ScriptedHuman([strategy], [7 + e]), FetchQuestSim(1), []
        for action in actions.astype(np.float32):
            states.append(sim.states()[0])
            np.testing.assert_array_equal(human.act(sim)[0], action[:2])
            sim.step(action[None])
        assert np.abs(actions[:, :2]).max() > 0.1
        z = np.stack([rec.scalars(f"{p}/latent/z_{i}")[1] for i in range(2)], axis=1)
        psi = np.stack([rec.scalars(f"{p}/latent/psi_{i}")[1] for i in range(2)], axis=1)
        np.testing.assert_array_equal(z, psi)
        obs = torch.from_numpy(_histories(np.stack(states)))
        with torch.no_grad():
            inferred = policy.model.psi(obs, torch.from_numpy(actions[:, :2].astype(np.float32)))
            robot = policy.model.actor(obs, inferred)[:, 2:]
        np.testing.assert_allclose(z, inferred.numpy(), atol=1e-5)
        np.testing.assert_allclose(actions[:, 2:], robot.numpy(), atol=1e-5)
        times, played = rec.scalars(f"{p}/partner/strategy")
        np.testing.assert_array_equal(times, np.arange(60))
        assert np.all(played == strategy)
        info = rec.static(f"{p}/info", "TextDocument:text")[0]
        assert "| partner | scripted |" in info and f"| partner seed | {7 + e} |" in info
        assert f"| partner strategy | {strategy} |" in info and "| ended by | step cap |" in info
    assert ("TimeSeries", "rollout_2/partner") in rec.views


def test_replay_of_chosen_episodes_records_those_demos(
    make_tiny_dataset, make_checkpoint, read_rrd, tmp_path
):
    root = make_tiny_dataset(num_train=2, num_heldout=2)
    out = tmp_path / "chosen.rrd"
    argv = ["--partner", "replay", "--dataset.root", str(root), "--episode", "3", "0"]
    assert _rollout(make_checkpoint(history=HISTORY), out, *argv) == 0
    rec = read_rrd(out)
    data = open_dataset(root).hf_dataset.with_format("numpy")[:]
    for e, demo_index in enumerate((3, 0)):
        demo = data[ACTION][data["episode_index"] == demo_index]
        _, actions = _scene_states(rec, f"rollout_{e}")
        np.testing.assert_allclose(actions[:, :2], demo[:, :2], atol=1e-6)
        _, label = rec.scalars(f"rollout_{e}/partner/strategy")
        assert np.all(label == demo_index % 4)  # the tiny dataset's labels cycle over the episodes
        assert f"| replayed demo | {demo_index} |" in rec.static(f"rollout_{e}/info", "TextDocument:text")[0]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--partner", "scripted", "--strategy", "5"], "Unknown Fetch-Quest strategies [5]"),
        (["--strategy", "1"], "pass it with --partner scripted"),
        (["--partner", "scripted", "--episode", "0"], "pass them with --partner replay"),
        (["--partner", "self", "--split", "train"], "pass them with --partner replay"),
    ],
)
def test_partner_options_that_do_not_apply_are_refused(make_checkpoint, tmp_path, capsys, extra, message):
    assert _rollout(make_checkpoint(history=HISTORY), tmp_path / "x.rrd", *extra) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x.rrd").exists()


def test_replaying_an_episode_the_dataset_lacks_is_refused(
    make_tiny_dataset, make_checkpoint, tmp_path, capsys
):
    root = make_tiny_dataset(num_train=1, num_heldout=1)
    argv = ["--partner", "replay", "--dataset.root", str(root), "--episode", "5"]
    assert _rollout(make_checkpoint(history=HISTORY), tmp_path / "x.rrd", *argv) == 2
    assert "has episodes 0..1" in capsys.readouterr().err


def test_replay_without_a_dataset_is_refused(make_checkpoint, tmp_path, capsys):
    assert _rollout(make_checkpoint(history=HISTORY), tmp_path / "x.rrd", "--partner", "replay") == 2
    assert "--dataset.root" in capsys.readouterr().err


def test_a_checkpoint_for_another_state_is_refused(make_checkpoint, tmp_path, capsys):
    assert _rollout(make_checkpoint(state_dim=12, history=HISTORY), tmp_path / "x.rrd") == 2
    assert "12-D states" in capsys.readouterr().err


def test_a_folder_without_a_checkpoint_is_refused(tmp_path, capsys):
    assert _rollout(tmp_path, tmp_path / "x.rrd") == 2
    assert "not a policy checkpoint" in capsys.readouterr().err


def test_an_ls_discriminator_is_rebuilt_as_ls_from_the_runs_train_config(make_checkpoint, tmp_path):
    ckpt = make_checkpoint(history=HISTORY, name="train/checkpoints/000002")
    torch.manual_seed(4)
    disc = Discriminator(HISTORY * 10, 4, hidden=16, loss="ls").eval()
    (ckpt.parent / TRAINING_STATE_DIR).mkdir()
    save_model(disc, str(ckpt.parent / TRAINING_STATE_DIR / DISCRIMINATOR_FILE))
    (ckpt / "train_config.json").write_text(json.dumps({"disc_loss": "ls", "disc_hidden": 16}))
    obs, actions = torch.randn(8, HISTORY * 10) * 3, torch.randn(8, 4) * 3

    loaded = load_discriminator(find_discriminator(ckpt), HISTORY * 10, 4, *discriminator_config(ckpt))
    with torch.no_grad():
        torch.testing.assert_close(loaded(obs, actions), disc(obs, actions))
        # The same weights read as the default BCE network score differently.
        as_bce = load_discriminator(find_discriminator(ckpt), HISTORY * 10, 4)
        assert not torch.allclose(as_bce(obs, actions), disc(obs, actions), atol=1e-3)
    assert loaded.loss == "ls"


def test_a_discriminator_whose_width_disagrees_with_the_train_config_is_refused(make_checkpoint, tmp_path):
    path = tmp_path / "disc.safetensors"
    save_model(Discriminator(HISTORY * 10, 4, hidden=16), str(path))
    with pytest.raises(ValueError, match="disc_hidden=32"):
        load_discriminator(path, HISTORY * 10, 4, "bce", 32)
