"""Behaviour cloning with held-out early stopping: stops when the held-out loss stops improving, keeps
the best epoch's weights, and leaves the fixed-epoch warm start as it was."""

from __future__ import annotations

import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_STATE

from cogail_lerobot.data.expert import ExpertData
from cogail_lerobot.gail.trainer import bc_warm_start, split_for_cloning
from cogail_lerobot.policies.cogail_bc.configuration_cogail_bc import CogailBcConfig
from cogail_lerobot.policies.cogail_bc.modeling_cogail_bc import CogailBcPolicy


def _noise(n: int, seed: int) -> ExpertData:
    """Actions unrelated to the states: whatever a clone learns of the train set is overfitting."""
    gen = torch.Generator().manual_seed(seed)
    return ExpertData(torch.rand(n, 100, generator=gen), torch.rand(n, 4, generator=gen) * 2 - 1, None)


def _setup():
    torch.manual_seed(0)
    config = CogailBcConfig(device="cpu", actor_hidden=(256, 256))
    config.input_features = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(10,))}
    config.output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(4,))}
    policy = CogailBcPolicy(config)
    return policy, torch.optim.Adam(policy.parameters(), lr=3e-3), torch.Generator().manual_seed(0)


def _val_loss(policy, validation: ExpertData) -> float:
    with torch.no_grad():
        return policy.offline_losses(
            validation.obs, validation.actions, None, torch.Generator().manual_seed(0)
        )[0].item()


def test_cloning_stops_when_the_held_out_loss_stops_improving_and_keeps_the_best_weights():
    policy, optimizer, generator = _setup()
    train, validation = _noise(64, 1), _noise(64, 2)
    result = bc_warm_start(policy, optimizer, train, 200, 16, generator, validation, patience=3)
    assert result.epochs < 200 and result.epochs - result.best_epoch == 3
    assert _val_loss(policy, validation) == pytest.approx(result.best_val_loss)
    assert result.train_loss < result.best_val_loss  # it had begun to fit the train noise


def test_without_patience_cloning_runs_every_epoch():
    policy, optimizer, generator = _setup()
    result = bc_warm_start(policy, optimizer, _noise(64, 1), 7, 16, generator, _noise(64, 2), patience=0)
    assert (result.epochs, result.best_epoch, result.best_val_loss) == (7, None, None)


def test_the_held_out_slice_is_spread_over_the_train_episodes():
    cloned, held = split_for_cloning(list(range(20)), 0.1)
    assert held == [0, 19] and cloned == list(range(1, 19))
    assert split_for_cloning([3, 4], 0.1) == ([4], [3])
    with pytest.raises(ValueError, match="holds out all 1 train episodes"):
        split_for_cloning([3], 0.5)


def test_alpha1_cloning_is_stopped_by_its_cloning_term_not_its_classifier():
    from cogail_lerobot.policies.cogail_alpha1.configuration_cogail_alpha1 import CogailAlpha1Config
    from cogail_lerobot.policies.cogail_alpha1.modeling_cogail_alpha1 import CogailAlpha1Policy

    torch.manual_seed(0)
    config = CogailAlpha1Config(device="cpu", bc_code="psi", actor_hidden=(64, 64))
    config.input_features = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(10,))}
    config.output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(4,))}
    policy = CogailAlpha1Policy(config)
    gen = torch.Generator().manual_seed(3)
    train, validation = _noise(64, 1), _noise(64, 2)
    train.labels, validation.labels = (torch.randint(0, 4, (64,), generator=gen) for _ in range(2))
    optimizer = torch.optim.Adam(policy.parameters(), lr=3e-3)
    result = bc_warm_start(policy, optimizer, train, 60, 16, torch.Generator().manual_seed(0), validation, 3)
    with torch.no_grad():
        total, terms = policy.offline_losses(
            validation.obs, validation.actions, validation.labels, torch.Generator().manual_seed(0)
        )
    # The kept epoch is the best one by the held-out cloning MSE; the whole objective is larger.
    assert terms["bc_loss"] == pytest.approx(result.best_val_loss)
    assert total.item() > result.best_val_loss + 0.1
