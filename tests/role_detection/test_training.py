"""The role detector: learning, prefix accuracy, online use, checkpoints, the `train` command, bad input."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.policies.factory import get_policy_class, make_policy
from lerobot.utils.constants import ACTION, OBS_STATE

from cogail_lerobot.data.schema import ROLE_LABEL
from cogail_lerobot.data.writer import load_split, open_dataset
from cogail_lerobot.policies import OBS_HUMAN_ACTION, CogailRoleDetectorConfig
from cogail_lerobot.policies.cogail_role_detector.modeling_cogail_role_detector import (
    CogailRoleDetectorPolicy,
)
from cogail_lerobot.role_detection import commands
from cogail_lerobot.role_detection.sequences import load_role_sequences
from cogail_lerobot.role_detection.training import decision_steps, evaluate_detector, train_detector


def detector_config(**fields) -> CogailRoleDetectorConfig:
    config = CogailRoleDetectorConfig(device="cpu", **fields)
    config.input_features = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(10,))}
    config.output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(4,))}
    return config


UNIT_STATS = {
    ACTION: {"mean": np.zeros(4), "std": np.ones(4)},
    OBS_STATE: {"mean": np.zeros(10), "std": np.ones(10)},
}


def test_detector_learns_separable_roles_well_above_chance(trained_detector):
    result, _ = trained_detector
    assert result.heldout.accuracy >= 0.9 and result.train.accuracy >= 0.9  # chance is 0.5
    # The roles show in the first 4 steps only, so the detector must be sure within them and stay so.
    assert result.heldout.steps_needed is not None and result.heldout.steps_needed <= 4
    assert (result.heldout.decision_steps[result.heldout.decision_steps > 0] <= 4).all()


def test_training_writes_checkpoint_curves_and_results(trained_detector):
    result, root = trained_detector
    out = result.output_dir
    assert sorted(p.name for p in out.iterdir()) == [
        "prefix_accuracy.png",
        "pretrained_model",
        "role_detector.json",
        "training_curve.png",
    ]
    assert (out / "training_curve.png").stat().st_size > 0 and (
        out / "prefix_accuracy.png"
    ).stat().st_size > 0
    report = json.loads((out / "role_detector.json").read_text())
    heldout = report["heldout"]
    assert heldout["num_episodes"] == len(load_split(root)["heldout"]) == len(heldout["episodes"])
    assert len(heldout["accuracy_by_prefix"]) == 17  # the longest held-out episode, 15 + 2 steps
    assert heldout["accuracy"] == heldout["accuracy_by_prefix"][-1]
    assert [row["epoch"] for row in report["history"]] == list(range(1, 41))
    assert {"train_loss", "heldout_accuracy", "heldout_mean_prefix_accuracy"} <= set(report["history"][0])
    assert report["history"][-1]["train_loss"] < report["history"][0]["train_loss"]
    assert report["detector"] == {
        "rnn": "gru",
        "hidden_dim": 64,
        "use_state": False,
        "sequence_length": 100,
        "n_roles": 2,
    }


def test_save_and_load_round_trip_gives_identical_outputs(trained_detector, tmp_path):
    result, root = trained_detector
    loaded = get_policy_class("cogail_role_detector").from_pretrained(result.checkpoint)
    assert isinstance(loaded, CogailRoleDetectorPolicy)
    sequences = load_role_sequences(open_dataset(root), load_split(root)["heldout"], 100)
    again = evaluate_detector(loaded, sequences)
    np.testing.assert_array_equal(again.accuracy_by_prefix, result.heldout.accuracy_by_prefix)
    np.testing.assert_array_equal(again.decision_steps, result.heldout.decision_steps)
    # The input statistics travel in the checkpoint: a copy saved and loaded again matches bit for bit.
    loaded.save_pretrained(tmp_path / "copy")
    copy = CogailRoleDetectorPolicy.from_pretrained(tmp_path / "copy")
    assert torch.isfinite(copy.model.input_mean).all() and torch.isfinite(copy.model.input_std).all()
    actions, states = sequences.actions[..., :2], sequences.states
    torch.testing.assert_close(copy.sequence_logits(actions, states), loaded.sequence_logits(actions, states))
    assert dataclasses.asdict(copy.config) == dataclasses.asdict(loaded.config)


def test_stats_come_from_the_dataset_and_are_stored_with_the_weights(trained_detector):
    result, root = trained_detector
    stats = open_dataset(root).meta.stats
    loaded = CogailRoleDetectorPolicy.from_pretrained(result.checkpoint)
    np.testing.assert_allclose(loaded.model.input_mean.numpy(), stats[ACTION]["mean"][:2], rtol=1e-6)
    np.testing.assert_allclose(loaded.model.input_std.numpy(), stats[ACTION]["std"][:2], rtol=1e-6)


@pytest.mark.parametrize("rnn", ["gru", "lstm"])
@pytest.mark.parametrize("use_state", [False, True])
def test_online_steps_give_the_sequence_probabilities_and_stop_after_the_sequence(rnn, use_state):
    torch.manual_seed(0)
    detector = CogailRoleDetectorPolicy(
        detector_config(rnn=rnn, use_state=use_state, sequence_length=5), UNIT_STATS
    )
    actions, states = torch.randn(3, 8, 2), torch.rand(3, 8, 10)
    expected = detector.sequence_logits(actions, states).softmax(-1)
    detector.reset()
    online = [
        detector.select_action({OBS_HUMAN_ACTION: actions[:, t], OBS_STATE: states[:, t]}) for t in range(8)
    ]
    torch.testing.assert_close(torch.stack(online[:5], dim=1), expected[:, :5])
    for late in online[5:]:  # past sequence_length the answer stays the last one read
        torch.testing.assert_close(late, online[4])
    detector.reset()
    first = detector.select_action({OBS_HUMAN_ACTION: actions[:, 0], OBS_STATE: states[:, 0]})
    torch.testing.assert_close(first, expected[:, 0])
    torch.testing.assert_close(detector.prior(3), detector.model.head.bias.softmax(-1).expand(3, 2))


def test_the_state_changes_the_answer_only_with_use_state():
    torch.manual_seed(0)
    actions, states = torch.randn(2, 6, 2), torch.rand(2, 6, 10)
    for use_state in (False, True):
        detector = CogailRoleDetectorPolicy(detector_config(use_state=use_state), UNIT_STATS)
        changed = detector.sequence_logits(actions, states + 1) - detector.sequence_logits(actions, states)
        assert bool(changed.abs().max() > 1e-4) is use_state


def test_decision_step_is_one_past_the_last_wrong_step():
    correct = np.array(
        [
            [True, True, True, True],  # right from the first step
            [False, True, False, True],  # right for good from step 4
            [True, True, True, False],  # ends wrong
        ]
    )
    assert decision_steps(correct).tolist() == [1, 4, -1]


def test_prefix_accuracy_holds_the_final_prediction_of_short_episodes(trained_detector):
    result, root = trained_detector
    detector = CogailRoleDetectorPolicy.from_pretrained(result.checkpoint)
    sequences = load_role_sequences(open_dataset(root), load_split(root)["heldout"], 100)
    assert sequences.lengths.min() < sequences.actions.shape[1]  # some episodes end before the horizon
    logits = detector.sequence_logits(sequences.actions[..., :2], sequences.states)
    final = logits.argmax(-1).gather(1, (sequences.lengths - 1)[:, None]).squeeze(1)
    expected = (final == sequences.roles).float().mean().item()
    assert evaluate_detector(detector, sequences).accuracy == pytest.approx(expected)


def test_sequences_are_padded_per_episode_with_one_role_each(make_role_dataset):
    root = make_role_dataset(num_train=4, num_heldout=2, steps=6)
    dataset = open_dataset(root)
    sequences = load_role_sequences(dataset, [5, 0, 1], max_steps=7)
    assert sequences.lengths.tolist() == [7, 6, 7]  # episode lengths 6 + i % 3, cut at 7
    assert sequences.roles.tolist() == [1, 0, 1]
    assert sequences.actions.shape == (3, 7, 4) and sequences.states.shape == (3, 7, 10)
    assert not sequences.actions[1, 6].any() and sequences.pad[1].tolist() == [False] * 6 + [True]
    column = dataset.hf_dataset.with_format("numpy", columns=[ACTION, "episode_index"])[:]
    np.testing.assert_array_equal(
        sequences.actions[0].numpy(), column[ACTION][column["episode_index"] == 5][:7]
    )
    assert sequences.batch()[ROLE_LABEL].tolist() == [1, 0, 1]


def test_train_command_writes_the_detector_and_prints_the_accuracy(make_role_dataset, tmp_path, capsys):
    root = make_role_dataset(num_train=6, num_heldout=2)
    out = tmp_path / "det"
    argv = ["train", f"--dataset.root={root}", f"--output_dir={out}", "--epochs", "3", "--seed", "1"]
    assert (
        commands.main([*argv, "--detector.hidden_dim=8", "--detector.rnn=lstm", "--detector.device=cpu"]) == 0
    )
    assert "held-out: accuracy" in capsys.readouterr().out
    config = json.loads((out / "pretrained_model" / "config.json").read_text())
    assert (config["type"], config["hidden_dim"], config["rnn"]) == ("cogail_role_detector", 8, "lstm")
    assert commands.main(argv) == 2  # the output folder exists now
    assert "already exists" in capsys.readouterr().err


def test_a_train_split_with_one_role_fails_and_leaves_nothing_behind(make_role_dataset, tmp_path):
    root = make_role_dataset(num_train=1, num_heldout=2)
    out = tmp_path / "det"
    with pytest.raises(ValueError, match="holds only role 0"):
        train_detector(root, out, detector_config(), epochs=1, progress=False)
    assert not out.exists() and not list(tmp_path.glob(".det.partial-*"))


def test_a_detector_without_statistics_refuses_to_run():
    detector = CogailRoleDetectorPolicy(detector_config())
    with pytest.raises(ValueError, match="no input statistics.*make_policy"):
        detector.select_action({OBS_HUMAN_ACTION: torch.zeros(1, 2)})


def test_make_policy_builds_it_from_the_dataset(make_role_dataset):
    meta = open_dataset(make_role_dataset(num_train=2, num_heldout=1)).meta
    detector = make_policy(CogailRoleDetectorConfig(device="cpu", use_state=True), ds_meta=meta)
    assert detector.config.input_dim == 12
    np.testing.assert_allclose(
        detector.model.input_mean[2:].numpy(), meta.stats[OBS_STATE]["mean"], rtol=1e-6
    )


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda d: d.select_action({OBS_STATE: torch.zeros(1, 10)}), "observation.human_action.*\\(B, 2\\)"),
        (lambda d: d.select_action({OBS_HUMAN_ACTION: torch.zeros(1, 3)}), "got \\(1, 3\\)"),
        (lambda d: d.forward({ACTION: torch.zeros(2, 4)}), "\\(B, T, 4\\)"),
    ],
)
def test_bad_input_is_rejected_with_the_problem_named(call, message):
    detector = CogailRoleDetectorPolicy(detector_config(), UNIT_STATS)
    with pytest.raises(ValueError, match=message):
        call(detector)


def test_config_rejects_bad_fields():
    with pytest.raises(ValueError, match="`rnn` must be one of"):
        CogailRoleDetectorConfig(device="cpu", rnn="transformer")
    with pytest.raises(ValueError, match="n_roles"):
        CogailRoleDetectorConfig(device="cpu", n_roles=1)
