"""Builders for the protocol tests: the tiny scripted dataset, an untrained checkpoint, a stand-in robot."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.policies.factory import get_policy_class
from lerobot.utils.constants import ACTION, OBS_STATE, PRETRAINED_MODEL_DIR
from torch import nn

from cogail_lerobot.policies import CogailAlpha1Config
from cogail_lerobot.policies.cogail.configuration_cogail import OBS_HUMAN_ACTION


@pytest.fixture
def scripted_root(tmp_path: Path) -> Path:
    """The ``fetch_quest_tiny`` recipe's dataset: one successful scripted demo per strategy and split."""
    from cogail_lerobot.data.recipes import build_dataset, load_recipe

    root = tmp_path / "fetch_quest_tiny"
    build_dataset(load_recipe("fetch_quest_tiny"), root=root, progress=False)
    return root


@pytest.fixture
def make_checkpoint(tmp_path: Path) -> Callable[..., Path]:
    """``make_checkpoint(name="ckpt", seed=0, cls=CogailAlpha1Config, sizes=(10, 4))``: an untrained
    co-policy of (state, joint action) ``sizes`` (default Fetch-Quest's) saved as a LeRobot
    ``pretrained_model`` folder (the protocols only need something that plays)."""

    def build(name: str = "ckpt", seed: int = 0, cls=CogailAlpha1Config, sizes=(10, 4)) -> Path:
        config = cls(device="cpu", z_seed=0)
        config.input_features = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(sizes[0],))}
        config.output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(sizes[1],))}
        torch.manual_seed(seed)
        path = tmp_path / name / PRETRAINED_MODEL_DIR
        get_policy_class(config.type)(config).save_pretrained(path)
        return path

    return build


class PlannedRobot(nn.Module):
    """A stand-in co-policy whose robot plays planned per-step actions (N, 2) and whose ψ is the human's
    action itself, so the codes say what the partner did. Driven through ``select_action``, as the
    protocols drive every policy."""

    def __init__(self, plan: np.ndarray, human_dim: int = 2, state_dim: int = 10, history: int = 10):
        super().__init__()
        self.config = SimpleNamespace(
            human_action_dim=human_dim, history=history, state_dim=state_dim, latent_dim=2, z_mode="infer"
        )
        self.log_std = nn.Parameter(torch.zeros(human_dim + plan.shape[-1]))
        self.plan, self.t, self.seen_human = plan, 0, []

    def reset(self) -> None:
        self.t = 0

    def select_action(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        robot = torch.from_numpy(self.plan[min(self.t, len(self.plan) - 1)])
        self.t += 1
        human = batch.get(OBS_HUMAN_ACTION)
        if human is not None:
            self.seen_human.append(human.clone())
        self.last_codes = torch.zeros(len(robot), 2) if human is None else human[:, :2].clone()
        if self.config.z_mode == "prior":  # self-play: both halves, the human's standing still
            return torch.cat([torch.zeros_like(robot), robot], dim=1)
        return robot


@pytest.fixture
def planned_robot() -> Callable[[np.ndarray], PlannedRobot]:
    """``planned_robot(plan)`` with ``plan`` (T, N, 2) the robot's action at each step."""
    return PlannedRobot
