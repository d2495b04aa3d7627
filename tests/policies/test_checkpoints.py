"""Checkpoints: save_pretrained / from_pretrained, LeRobot's factories on a saved dir, push_to_hub offline."""

from __future__ import annotations

import dataclasses
import json
import shutil
import socket
from pathlib import Path
from types import SimpleNamespace

import huggingface_hub
import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature, PreTrainedConfig
from lerobot.configs.default import DatasetConfig
from lerobot.configs.train import TrainPipelineConfig
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.policies.factory import get_policy_class, make_policy, make_pre_post_processors
from lerobot.utils.constants import ACTION, OBS_STATE
from torch.utils.data import DataLoader

from cogail_lerobot.data.schema import ROLE_LABEL, STRATEGY_LABEL
from cogail_lerobot.data.writer import open_dataset
from cogail_lerobot.policies import CogailAlpha1Config, CogailBcConfig, CogailConfig, MaGailConfig

TYPES = (CogailConfig, CogailAlpha1Config, MaGailConfig, CogailBcConfig)


def build(cls, **fields):
    config = cls(device="cpu", z_seed=0, **fields)
    config.input_features = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(10,))}
    config.output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(4,))}
    torch.manual_seed(0)
    return get_policy_class(config.type)(config)


def window_batch() -> dict[str, torch.Tensor]:
    gen = torch.Generator().manual_seed(0)
    return {
        OBS_STATE: torch.rand(8, 10, 10, generator=gen),
        ACTION: torch.rand(8, 4, generator=gen) - 0.5,
        STRATEGY_LABEL: torch.arange(8) % 4,
    }


def outputs(policy, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
    """(offline loss, first prior-mode action) for fixed randomness."""
    torch.manual_seed(1)
    loss, _ = policy.forward(batch)
    policy.reset()
    policy.set_z_seed(2)
    return loss.detach(), policy.select_action({OBS_STATE: batch[OBS_STATE][:, -1]})


@pytest.mark.parametrize("cls", TYPES, ids=lambda cls: cls.__name__)
def test_save_and_from_pretrained_round_trip(cls, tmp_path):
    policy = build(cls, history=4, lambda_a=0.0 if cls is MaGailConfig else 0.2)
    policy.save_pretrained(tmp_path / "ckpt")
    assert sorted(p.name for p in (tmp_path / "ckpt").iterdir()) == ["config.json", "model.safetensors"]
    assert json.loads((tmp_path / "ckpt" / "config.json").read_text())["type"] == policy.name

    loaded = get_policy_class(policy.name).from_pretrained(tmp_path / "ckpt")
    assert type(loaded) is type(policy)
    assert dataclasses.asdict(loaded.config) == dataclasses.asdict(policy.config)
    state, loaded_state = policy.state_dict(), loaded.state_dict()
    assert state.keys() == loaded_state.keys()
    assert all(torch.equal(state[k], loaded_state[k]) for k in state)
    batch = window_batch()
    batch[OBS_STATE] = batch[OBS_STATE][:, :4]
    for a, b in zip(outputs(policy, batch), outputs(loaded, batch), strict=True):
        assert torch.equal(a, b)


def test_lerobots_factories_load_a_saved_checkpoint_with_its_processors(make_tiny_dataset, tmp_path):
    root = make_tiny_dataset(num_train=3, num_heldout=0)
    meta = open_dataset(root).meta
    config = CogailAlpha1Config(device="cpu", z_seed=0)
    policy = make_policy(config, ds_meta=meta)
    preprocessor, postprocessor = make_pre_post_processors(config, dataset_stats=meta.stats)
    checkpoint = tmp_path / "pretrained_model"
    for part in (policy, preprocessor, postprocessor):
        part.save_pretrained(checkpoint)

    loaded_config = PreTrainedConfig.from_pretrained(checkpoint)
    loaded_config.pretrained_path = checkpoint
    loaded = make_policy(loaded_config, ds_meta=meta)
    loaded_pre, loaded_post = make_pre_post_processors(loaded_config, pretrained_path=str(checkpoint))

    dataset = open_dataset(root, delta_timestamps=resolve_delta_timestamps(config, meta))
    raw = next(iter(DataLoader(dataset, batch_size=16, shuffle=False)))
    batch, loaded_batch = preprocessor(dict(raw)), loaded_pre(dict(raw))
    # The reloaded pipeline is rebuilt with LeRobot's default converter and must still keep the labels.
    for key in (STRATEGY_LABEL, ROLE_LABEL):
        assert torch.equal(loaded_batch[key], raw[key])
    for a, b in zip(outputs(policy, batch), outputs(loaded, loaded_batch), strict=True):
        assert torch.equal(a, b)
    loaded.reset()
    action = loaded_post(loaded.select_action({OBS_STATE: raw[OBS_STATE][:2, -1]}))
    assert action.shape == (2, 4) and action.device.type == "cpu"


@pytest.fixture
def fake_hub(monkeypatch, tmp_path) -> dict:
    """Record what would be uploaded; any real connection attempt fails the test."""

    def no_network(*args, **kwargs):
        raise AssertionError("the test tried to reach the network")

    monkeypatch.setattr(socket.socket, "connect", no_network)
    uploads: dict = {"created": [], "folders": {}}

    def create_repo(self, repo_id, **kwargs):
        uploads["created"].append(repo_id)
        return SimpleNamespace(repo_id=repo_id)

    def upload_folder(self, *, repo_id, folder_path, **kwargs):
        copy = tmp_path / "uploaded" / repo_id.replace("/", "__") / str(len(uploads["folders"]))
        shutil.copytree(folder_path, copy)
        uploads["folders"].setdefault(repo_id, []).append(copy)
        return SimpleNamespace(repo_url=SimpleNamespace(url=f"https://huggingface.co/{repo_id}"))

    monkeypatch.setattr(huggingface_hub.HfApi, "create_repo", create_repo)
    monkeypatch.setattr(huggingface_hub.HfApi, "upload_folder", upload_folder)
    monkeypatch.setattr(huggingface_hub.ModelCard, "validate", lambda self, *args, **kwargs: None)
    return uploads


def test_push_model_to_hub_uploads_a_loadable_checkpoint(fake_hub):
    policy = build(CogailAlpha1Config, repo_id="someone/cogail-alpha1")
    train_config = TrainPipelineConfig(dataset=DatasetConfig(repo_id="cogail/tiny"), policy=policy.config)
    policy.push_model_to_hub(train_config)

    assert fake_hub["created"] == ["someone/cogail-alpha1"]
    (folder,) = fake_hub["folders"]["someone/cogail-alpha1"]
    names = sorted(p.name for p in Path(folder).iterdir())
    assert names == ["README.md", "config.json", "model.safetensors", "train_config.json"]
    assert "cogail_alpha1" in (folder / "README.md").read_text()
    loaded = get_policy_class("cogail_alpha1").from_pretrained(folder)
    for a, b in zip(outputs(policy, window_batch()), outputs(loaded, window_batch()), strict=True):
        assert torch.equal(a, b)


def test_push_to_hub_of_policy_and_processors_uploads_their_files(fake_hub):
    policy = build(CogailConfig)
    preprocessor, _ = make_pre_post_processors(policy.config)
    policy.push_to_hub("someone/cogail")
    preprocessor.push_to_hub("someone/cogail")
    policy_folder, processor_folder = fake_hub["folders"]["someone/cogail"]
    assert sorted(p.name for p in policy_folder.iterdir()) == ["config.json", "model.safetensors"]
    assert "policy_preprocessor.json" in {p.name for p in processor_folder.iterdir()}


def test_the_shipped_checkpoint_preprocessor_carries_the_label_columns():
    # Fine-tuning it with lerobot-train needs alpha-1's strategy labels to reach the policy.
    from lerobot.processor import PolicyProcessorPipeline

    from cogail_lerobot.demo import SHIPPED_CHECKPOINT

    pre = PolicyProcessorPipeline.from_pretrained(
        SHIPPED_CHECKPOINT, config_filename="policy_preprocessor.json"
    )
    batch = {
        "observation.state": torch.zeros(2, 10),
        "action": torch.zeros(2, 4),
        "strategy_label": torch.tensor([[1], [2]]),
        "role_label": torch.tensor([[1], [0]]),
    }
    out = pre(batch)
    assert out["strategy_label"].tolist() == [[1], [2]] and out["role_label"].tolist() == [[1], [0]]
