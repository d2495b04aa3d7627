"""Checkpoints in LeRobot's layout, plus the trainer state that makes ``--resume=true`` exact.

    OUT/checkpoints/<update>/pretrained_model/   config.json, model.safetensors, processors,
                                                 train_config.json (LeRobot's save_checkpoint)
    OUT/checkpoints/<update>/training_state/     training_step.json, rng_state.safetensors,
                                                 policy/ and discriminator/ optimiser states (LeRobot's)
                                                 discriminator.safetensors, gail_state.safetensors,
                                                 gail_state.json (this module)
    OUT/checkpoints/last -> <update>             OUT/checkpoints/best/ (best replay success)

The trainer state is the discriminator, the reward scaler, the RNGs and the self-play episodes in
flight (simulator, histories, codes), so a resumed Fetch-Quest run continues exactly where the killed one
stopped. The handover's robosuite episodes cannot be saved: a resumed handover run keeps everything else
and starts fresh episodes (``EpisodeStreams.state_dict``).
Everything is safetensors or JSON. A checkpoint is written under a temporary name and renamed into place,
so a run killed while saving leaves the previous checkpoint intact and no partial one.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from lerobot.common.train_utils import (
    get_step_checkpoint_dir,
    load_training_state,
    save_checkpoint,
    update_last_checkpoint,
)
from lerobot.utils.constants import CHECKPOINTS_DIR, PRETRAINED_MODEL_DIR, TRAINING_STATE_DIR
from safetensors.torch import load_file, load_model, save_file, save_model

from cogail_lerobot.gail.discriminator import Discriminator
from cogail_lerobot.gail.normalizer import ReturnScaler
from cogail_lerobot.gail.rollout import EpisodeStreams
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy

DISCRIMINATOR_FILE = "discriminator.safetensors"
STATE_TENSORS_FILE = "gail_state.safetensors"
STATE_JSON_FILE = "gail_state.json"
BEST_DIR = "best"
BEST_INFO_FILE = "best.json"


@dataclass
class TrainState:
    """Everything that changes while training runs."""

    policy: CogailPolicy
    disc: Discriminator
    optimizers: dict[str, torch.optim.Optimizer]
    streams: EpisodeStreams
    scaler: ReturnScaler
    generator: torch.Generator
    """Draws action noise, minibatch orders, gradient-penalty mixes and BC codes."""
    rng: np.random.Generator
    """Draws the jitter of the strategy prior."""
    update: int = 0
    """Updates completed."""
    best_success: float = -1.0


def save_training_checkpoint(cfg, state: TrainState, preprocessor, postprocessor) -> Path:
    """Write the checkpoint of ``state.update`` and point ``checkpoints/last`` at it."""
    final = get_step_checkpoint_dir(cfg.output_dir, cfg.steps, state.update)
    partial = final.parent / f".partial-{final.name}"
    shutil.rmtree(partial, ignore_errors=True)
    try:
        save_checkpoint(
            checkpoint_dir=partial,
            step=state.update,
            cfg=cfg,
            policy=state.policy,
            optimizer=state.optimizers,
            preprocessor=preprocessor,
            postprocessor=postprocessor,
        )
        _save_trainer_state(partial / TRAINING_STATE_DIR, state)
        if final.exists():
            shutil.rmtree(final)
        partial.rename(final)
    finally:
        shutil.rmtree(partial, ignore_errors=True)
    update_last_checkpoint(final)
    return final


def load_training_checkpoint(checkpoint_dir: Path, state: TrainState) -> None:
    """Restore ``state`` (all but the policy weights, which ``make_policy`` loaded) from a checkpoint."""
    checkpoint_dir = Path(checkpoint_dir)
    update, state.optimizers, _ = load_training_state(checkpoint_dir, state.optimizers, None)
    training_state = checkpoint_dir / TRAINING_STATE_DIR
    load_model(state.disc, training_state / DISCRIMINATOR_FILE)
    tensors = load_file(training_state / STATE_TENSORS_FILE)
    info = json.loads((training_state / STATE_JSON_FILE).read_text())
    streams = {k.removeprefix("streams."): v.numpy() for k, v in tensors.items() if k.startswith("streams.")}
    state.streams.load_state_dict(streams)
    state.scaler.load_state_dict({"returns": tensors["scaler.returns"].numpy(), **info["scaler"]})
    if not state.streams.resumes_exactly:
        state.scaler.returns[:] = 0.0  # the discounted returns of episodes that are not continued
    state.generator.set_state(tensors["generator"])
    state.rng.bit_generator.state = info["rng"]
    state.update = update
    state.best_success = info["best_success"]


def save_best_checkpoint(cfg, state: TrainState, success: float, preprocessor, postprocessor) -> Path:
    """Replace ``checkpoints/best`` with the current policy (a loadable ``pretrained_model`` dir)."""
    best = Path(cfg.output_dir) / CHECKPOINTS_DIR / BEST_DIR
    partial = best.parent / f".partial-{BEST_DIR}"
    shutil.rmtree(partial, ignore_errors=True)
    try:
        model_dir = partial / PRETRAINED_MODEL_DIR
        state.policy.save_pretrained(model_dir)
        cfg.save_pretrained(model_dir)
        preprocessor.save_pretrained(model_dir)
        postprocessor.save_pretrained(model_dir)
        info = {"update": state.update, "env_steps": state.update * cfg.steps_per_update, "success": success}
        (partial / BEST_INFO_FILE).write_text(json.dumps(info, indent=2) + "\n")
        if best.exists():
            shutil.rmtree(best)
        partial.rename(best)
    finally:
        shutil.rmtree(partial, ignore_errors=True)
    return best


def _save_trainer_state(directory: Path, state: TrainState) -> None:
    save_model(state.disc, str(directory / DISCRIMINATOR_FILE))
    scaler = state.scaler.state_dict()
    tensors = {
        f"streams.{k}": torch.from_numpy(np.ascontiguousarray(v))
        for k, v in state.streams.state_dict().items()
    }
    tensors["scaler.returns"] = torch.from_numpy(scaler.pop("returns"))
    tensors["generator"] = state.generator.get_state()
    save_file(tensors, str(directory / STATE_TENSORS_FILE))
    info = {"scaler": scaler, "rng": state.rng.bit_generator.state, "best_success": state.best_success}
    (directory / STATE_JSON_FILE).write_text(json.dumps(info, indent=2) + "\n")
