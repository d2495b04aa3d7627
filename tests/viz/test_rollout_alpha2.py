"""``cogail viz rollout`` of an alpha-2 role switch: the detector's probabilities, acting and true role."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_STATE

from cogail_lerobot.data.metadata import load_metadata
from cogail_lerobot.policies import CogailRoleDetectorConfig
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy
from cogail_lerobot.policies.cogail_role_detector.modeling_cogail_role_detector import (
    CogailRoleDetectorPolicy,
)
from cogail_lerobot.policies.cogail_role_switch.modeling_cogail_role_switch import CogailRoleSwitchPolicy
from cogail_lerobot.viz import commands

HISTORY = 3


@pytest.fixture
def role_switch_checkpoint(make_checkpoint, tmp_path):
    """A role switch over two random co-policies and a random detector, saved as a checkpoint folder."""
    roles = [
        CogailPolicy.from_pretrained(make_checkpoint(history=HISTORY, seed=r, name=f"r{r}")) for r in (0, 1)
    ]
    config = CogailRoleDetectorConfig(device="cpu", hidden_dim=8)
    config.input_features = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(10,))}
    config.output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(4,))}
    stats = {
        ACTION: {"mean": np.zeros(4), "std": np.ones(4)},
        OBS_STATE: {"mean": np.zeros(10), "std": np.ones(10)},
    }
    torch.manual_seed(0)
    detector = CogailRoleDetectorPolicy(config, stats)
    path = tmp_path / "switch"
    CogailRoleSwitchPolicy.assemble(detector, roles, switch_rule="follow").save_pretrained(path)
    return path


def test_a_role_switch_replay_records_the_detectors_probabilities_and_both_roles(
    role_switch_checkpoint, make_tiny_dataset, read_rrd, tmp_path
):
    root = make_tiny_dataset(num_train=2, num_heldout=2)
    out = tmp_path / "switch.rrd"
    argv = ["rollout", "--policy.path", str(role_switch_checkpoint), "--partner", "replay"]
    assert commands.main([*argv, "--dataset.root", str(root), "--episodes", "2", "--save", str(out)]) == 0
    rec = read_rrd(out)
    labels = {e.episode_index: e.role for e in load_metadata(root).episodes}

    for e, demo in enumerate((2, 3)):
        group = f"rollout_{e}/role_detector"
        frames, p0 = rec.scalars(f"{group}/p_role_0")
        _, p1 = rec.scalars(f"{group}/p_role_1")
        _, acting = rec.scalars(f"{group}/acting_role")
        _, true = rec.scalars(f"{group}/true_role")
        _, action = rec.scalars(f"rollout_{e}/action/human_dcol")
        assert len(p0) == len(p1) == len(acting) == len(action) and np.array_equal(frames, np.arange(len(p0)))
        assert np.all((p0 >= 0) & (p0 <= 1)) and np.all((p1 >= 0) & (p1 <= 1))
        np.testing.assert_allclose(p0 + p1, 1.0, atol=1e-6)
        # "follow" acts with the more likely role.
        np.testing.assert_array_equal(acting, (p1 > p0).astype(float))
        np.testing.assert_array_equal(true, labels[demo])
    assert ("TimeSeries", "rollout_0/role_detector") in rec.views


def test_a_role_switch_self_play_is_refused(role_switch_checkpoint, tmp_path, capsys):
    argv = ["rollout", "--policy.path", str(role_switch_checkpoint), "--save", str(tmp_path / "x.rrd")]
    assert commands.main(argv) == 2
    assert "--partner replay" in capsys.readouterr().err
    assert not (tmp_path / "x.rrd").exists()
