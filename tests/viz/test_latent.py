"""``cogail viz latent``: ψ's codes of held-out frames, coloured by strategy, read back from the recording."""

from __future__ import annotations

import numpy as np
import torch
from lerobot.utils.constants import ACTION, OBS_STATE

from cogail_lerobot.data.writer import open_dataset
from cogail_lerobot.envs.history import history_windows
from cogail_lerobot.policies import CogailAlpha1Config
from cogail_lerobot.policies.cogail_alpha1.modeling_cogail_alpha1 import CogailAlpha1Policy
from cogail_lerobot.policies.ma_gail.configuration_ma_gail import MaGailConfig
from cogail_lerobot.viz import commands

HISTORY = 4


def _latent(ckpt, root, out, *extra: str) -> int:
    args = ["latent", "--policy.path", str(ckpt), "--dataset.root", str(root), *extra, "--save", str(out)]
    return commands.main(args)


def test_codes_are_psi_of_every_heldout_frame_with_the_strategy_as_class(
    make_tiny_dataset, make_checkpoint, read_rrd, tmp_path
):
    root = make_tiny_dataset(num_train=2, num_heldout=3)
    ckpt = make_checkpoint(CogailAlpha1Config, history=HISTORY)
    out = tmp_path / "latent.rrd"
    assert _latent(ckpt, root, out) == 0
    rec = read_rrd(out)
    policy = CogailAlpha1Policy.from_pretrained(ckpt)
    data = open_dataset(root).hf_dataset.with_format("numpy")[:]

    for index in (2, 3, 4):
        rows = data["episode_index"] == index
        states, actions = data[OBS_STATE][rows], data[ACTION][rows]
        policy.reset()
        expected = []
        with torch.no_grad():
            for state, action in zip(states, actions, strict=True):
                # The online path: one frame at a time through the policy's own history buffer.
                obs = policy.history_from_batch({OBS_STATE: torch.from_numpy(state[None])})
                expected.append(policy.model.psi(obs, torch.from_numpy(action[None, :2]))[0].numpy())
        codes = np.asarray(rec.static(f"codes/episode_{index}", "Points2D:positions"))
        np.testing.assert_allclose(codes, np.stack(expected), atol=1e-5)
        classes = rec.static(f"codes/episode_{index}", "Points2D:class_ids")
        assert classes == data["strategy_label"][rows].reshape(-1).tolist()
        times, markers = rec.points(f"codes/now/episode_{index}", "Points2D:positions")
        np.testing.assert_array_equal(times, data["frame_index"][rows])
        np.testing.assert_allclose(markers, codes, atol=1e-6)
    assert not any(entity.startswith(("codes/episode_0", "codes/episode_1")) for entity in rec.entities)
    (context,) = rec.static("codes", "AnnotationContext:context")
    strategies = sorted({int(s) for s in data["strategy_label"][data["episode_index"] >= 2].reshape(-1)})
    labels = [entry["class_description"]["info"]["label"] for entry in context]
    assert labels == [f"strategy {k}" for k in strategies]
    assert ("2D", "codes") in rec.views
    assert "| split | heldout |" in rec.static("info", "TextDocument:text")[0]


def test_history_windows_zero_pad_before_the_episode_start():
    states = np.arange(1, 13, dtype=np.float32).reshape(6, 2)
    windows, pad = history_windows(states, history=3)
    assert windows.shape == (6, 3, 2) and pad.shape == (6, 3)
    np.testing.assert_array_equal(windows[0], [[0, 0], [0, 0], [1, 2]])
    np.testing.assert_array_equal(windows[1], [[0, 0], [1, 2], [3, 4]])
    np.testing.assert_array_equal(windows[5], states[3:6])
    np.testing.assert_array_equal(pad[:3], [[True, True, False], [True, False, False], [False, False, False]])


def test_a_policy_without_strategy_code_is_refused(make_tiny_dataset, make_checkpoint, tmp_path, capsys):
    root = make_tiny_dataset(num_train=1, num_heldout=1)
    ckpt = make_checkpoint(MaGailConfig, history=HISTORY, lambda_a=0.0)
    assert _latent(ckpt, root, tmp_path / "x.rrd") == 2
    assert "no strategy code" in capsys.readouterr().err
    assert not (tmp_path / "x.rrd").exists()


def test_a_code_that_is_not_2d_is_refused(make_tiny_dataset, make_checkpoint, tmp_path, capsys):
    root = make_tiny_dataset(num_train=1, num_heldout=1)
    assert _latent(make_checkpoint(history=HISTORY, latent_dim=3), root, tmp_path / "x.rrd") == 2
    assert "3-D strategy code" in capsys.readouterr().err
