"""The project's touches of LeRobot internals: scoped to its own pipelines and policies, checked, and
failing with errors that say what to do."""

from __future__ import annotations

import json

import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.datasets import dataset_writer
from lerobot.policies.act.configuration_act import ACTConfig
from lerobot.policies.factory import get_policy_class, make_pre_post_processors
from lerobot.processor import TransitionKey, batch_to_transition, converters
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE

import cogail_lerobot  # noqa: F401  (imports every patch the project makes)
from cogail_lerobot import lerobot_compat
from cogail_lerobot.data.schema import LABEL_KEYS, ROLE_LABEL, STRATEGY_LABEL
from cogail_lerobot.lerobot_compat import DamagedCheckpointError, LeRobotCompatError
from cogail_lerobot.policies import CogailAlpha1Config, CogailConfig
from cogail_lerobot.policies.labels import LABEL_COLUMNS_STEP


def labelled_batch() -> dict[str, torch.Tensor]:
    return {
        OBS_STATE: torch.rand(4, 10),
        OBS_ENV_STATE: torch.rand(4, 3),
        ACTION: torch.rand(4, 4),
        STRATEGY_LABEL: torch.arange(4)[:, None],
        ROLE_LABEL: torch.ones(4, 1, dtype=torch.long),
        "index": torch.arange(4),
    }


def act_config() -> ACTConfig:
    config = ACTConfig(device="cpu")
    config.input_features = {
        OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(10,)),
        OBS_ENV_STATE: PolicyFeature(type=FeatureType.ENV, shape=(3,)),
    }
    config.output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(4,))}
    return config


def test_lerobots_default_converter_still_drops_the_label_columns():
    assert not set(LABEL_KEYS) & set(converters._COMPLEMENTARY_KEYS)
    complementary = batch_to_transition(labelled_batch())[TransitionKey.COMPLEMENTARY_DATA]
    assert set(complementary) == {"index"}


def test_a_stock_policys_pipelines_are_unaffected_fresh_or_reloaded(tmp_path):
    preprocessor, postprocessor = make_pre_post_processors(act_config())
    assert preprocessor.to_transition is batch_to_transition
    for part in (preprocessor, postprocessor):
        part.save_pretrained(tmp_path)
    reloaded, _ = make_pre_post_processors(act_config(), pretrained_path=str(tmp_path))
    assert reloaded.to_transition is batch_to_transition
    for pipeline in (preprocessor, reloaded):
        out = pipeline(labelled_batch())
        assert not set(LABEL_KEYS) & set(out) and "index" in out


@pytest.mark.parametrize("cls", [CogailConfig, CogailAlpha1Config])
def test_the_projects_pipelines_keep_the_labels_and_say_so_in_their_saved_config(cls, tmp_path):
    config = cls(device="cpu")
    config.input_features = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(10,))}
    config.output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(4,))}
    preprocessor, postprocessor = make_pre_post_processors(config)
    for part in (preprocessor, postprocessor):
        part.save_pretrained(tmp_path)
    steps = json.loads((tmp_path / "policy_preprocessor.json").read_text())["steps"]
    assert steps[-1] == {"registry_name": LABEL_COLUMNS_STEP, "config": {"keys": list(LABEL_KEYS)}}
    # The other steps keep their places, so the normaliser's state file keeps its name.
    assert [s["registry_name"] for s in steps[:-1]] == [
        "rename_observations_processor",
        "to_batch_processor",
        "device_processor",
        "normalizer_processor",
    ]
    reloaded, _ = make_pre_post_processors(config, pretrained_path=str(tmp_path))
    batch = labelled_batch()
    for pipeline in (preprocessor, reloaded):
        out = pipeline(dict(batch))
        for key in LABEL_KEYS:
            assert torch.equal(out[key], batch[key])


def test_a_lerobot_without_the_image_embedding_pass_is_named(monkeypatch):
    monkeypatch.delattr(dataset_writer, "embed_images")
    expected = r"dataset_writer\.embed_images.*lerobot==0\.6\.1"
    with pytest.raises(LeRobotCompatError, match=expected), lerobot_compat.skip_image_embedding():
        pass


def test_image_embedding_is_skipped_only_inside_the_block():
    original = dataset_writer.embed_images
    with lerobot_compat.skip_image_embedding():
        assert dataset_writer.embed_images is not original
    assert dataset_writer.embed_images is original


def saved_policy(tmp_path):
    config = CogailAlpha1Config(device="cpu", z_seed=0)
    config.input_features = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(10,))}
    config.output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(4,))}
    path = tmp_path / "pretrained_model"
    get_policy_class(config.type)(config).save_pretrained(path)
    return path


@pytest.mark.parametrize(
    "damage",
    [
        pytest.param(lambda data: data[: len(data) // 2], id="truncated"),
        pytest.param(lambda data: data[:5], id="truncated-in-header"),
        pytest.param(lambda data: b"", id="empty"),
        pytest.param(lambda data: b"<!DOCTYPE html><title>404</title>\n", id="not-safetensors"),
    ],
)
def test_loading_a_damaged_weight_file_names_it_and_says_what_to_do(tmp_path, damage):
    path = saved_policy(tmp_path)
    weights = path / "model.safetensors"
    weights.write_bytes(damage(weights.read_bytes()))
    with pytest.raises(DamagedCheckpointError) as raised:
        get_policy_class("cogail_alpha1").from_pretrained(path)
    message = str(raised.value)
    assert str(weights) in message
    assert "Download or copy the checkpoint again, retrain it, or pick another checkpoint" in message
    assert isinstance(raised.value, ValueError)  # the commands report ValueErrors as bad input


def test_a_lerobot_whose_pipelines_changed_converter_is_named(monkeypatch):
    monkeypatch.setattr(converters, "batch_to_transition", lambda batch: batch)
    with pytest.raises(LeRobotCompatError, match=r"DataProcessorPipeline.*batch_to_transition"):
        lerobot_compat._check_pipeline_internals()


def test_a_lerobot_whose_weight_loader_changed_is_named(monkeypatch):
    from lerobot.policies.pretrained import PreTrainedPolicy

    monkeypatch.delattr(PreTrainedPolicy, "_load_as_safetensor")
    with pytest.raises(LeRobotCompatError, match=r"PreTrainedPolicy\._load_as_safetensor.*installed lerobot"):
        lerobot_compat._check_policy_internals.__wrapped__()
