"""Train the role detector on a dataset's train split and measure how many steps it needs on the held-out one.

    OUT/pretrained_model/      the detector (config.json, model.safetensors with its input statistics)
    OUT/role_detector.json     settings, held-out accuracy per prefix length, decision step per episode,
                               and the per-epoch history
    OUT/training_curve.png     loss and accuracy per epoch (the paper's Fig. 9)
    OUT/prefix_accuracy.png    held-out accuracy against the number of steps read

The folder is written under a temporary name and renamed when complete, so a failed or interrupted run
leaves nothing at OUT.
"""

from __future__ import annotations

import json
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from lerobot.policies.factory import make_policy
from lerobot.utils.constants import PRETRAINED_MODEL_DIR
from lerobot.utils.random_utils import set_seed
from tqdm.auto import tqdm

from cogail_lerobot.data.metadata import load_split
from cogail_lerobot.data.writer import open_dataset
from cogail_lerobot.policies.cogail_role_detector.configuration_cogail_role_detector import (
    CogailRoleDetectorConfig,
)
from cogail_lerobot.policies.cogail_role_detector.modeling_cogail_role_detector import (
    CogailRoleDetectorPolicy,
)
from cogail_lerobot.role_detection.sequences import RoleSequences, load_role_sequences

RESULTS_FILE = "role_detector.json"
CURVE_FILE = "training_curve.png"
PREFIX_CURVE_FILE = "prefix_accuracy.png"
TARGET_ACCURACY = 0.95
"""Accuracy whose prefix length is reported as "steps needed"."""


@dataclass
class DetectorEvaluation:
    """How well a detector tells the roles of some episodes after each number of steps read."""

    loss: float
    """Mean cross-entropy over every real step."""
    accuracy_by_prefix: np.ndarray
    """(T,) fraction of episodes whose prediction after L = 1..T steps is right. An episode shorter than
    L counts with its final prediction."""
    decision_steps: np.ndarray
    """(E,) prefix length from which the prediction stays right to the end of the horizon; -1 when it
    ends wrong."""
    episodes: list[int]
    roles: np.ndarray

    @property
    def accuracy(self) -> float:
        """Accuracy after the whole horizon (each episode's final prediction)."""
        return float(self.accuracy_by_prefix[-1])

    @property
    def steps_needed(self) -> int | None:
        """Shortest prefix from which accuracy stays at or above ``TARGET_ACCURACY``; None if never."""
        below = np.flatnonzero(self.accuracy_by_prefix < TARGET_ACCURACY)
        if below.size == 0:
            return 1
        return None if below[-1] + 1 == len(self.accuracy_by_prefix) else int(below[-1] + 2)

    def to_dict(self) -> dict:
        decided = self.decision_steps[self.decision_steps > 0]
        return {
            "accuracy": self.accuracy,
            "loss": self.loss,
            "num_episodes": len(self.episodes),
            f"steps_to_{round(TARGET_ACCURACY * 100)}pct": self.steps_needed,
            "mean_decision_step": float(decided.mean()) if decided.size else None,
            "median_decision_step": float(np.median(decided)) if decided.size else None,
            "undecided_episodes": int((self.decision_steps < 0).sum()),
            "accuracy_by_prefix": [round(float(a), 4) for a in self.accuracy_by_prefix],
            "episodes": [
                {"episode_index": e, "role": int(r), "decision_step": int(d) if d > 0 else None}
                for e, r, d in zip(self.episodes, self.roles, self.decision_steps, strict=True)
            ],
        }


@dataclass
class DetectorTrainResult:
    """Where a training run wrote its outputs, and the final detector's evaluations."""

    output_dir: Path
    checkpoint: Path
    heldout: DetectorEvaluation | None
    train: DetectorEvaluation


@torch.no_grad()
def evaluate_detector(detector: CogailRoleDetectorPolicy, sequences: RoleSequences) -> DetectorEvaluation:
    """Prefix accuracy and decision steps of ``detector`` on ``sequences``, all episodes in one pass."""
    was_training = detector.training
    detector.eval()
    loss, _ = detector.forward(sequences.batch())
    a_h = detector.config.human_action_dim
    logits = detector.sequence_logits(sequences.actions[..., :a_h], sequences.states)
    detector.train(was_training)
    horizon = logits.shape[1]
    # Past an episode's end its last prediction stands.
    last = torch.minimum(torch.arange(horizon, device=logits.device)[None], sequences.lengths[:, None] - 1)
    predictions = logits.argmax(-1).gather(1, last)
    correct = (predictions == sequences.roles[:, None]).cpu().numpy()
    return DetectorEvaluation(
        loss=loss.item(),
        accuracy_by_prefix=correct.mean(axis=0),
        decision_steps=decision_steps(correct),
        episodes=list(sequences.episodes),
        roles=sequences.roles.cpu().numpy(),
    )


def decision_steps(correct: np.ndarray) -> np.ndarray:
    """(E,) for (E, T) per-step correctness: the prefix length (1-based) from which every later step is
    right, i.e. one past the last wrong step; -1 where the last step is wrong."""
    steps = np.arange(1, correct.shape[1] + 1)
    last_wrong = np.where(~correct, steps[None], 0).max(axis=1)
    return np.where(correct[:, -1], last_wrong + 1, -1)


def train_detector(
    dataset_root: str | Path,
    output_dir: str | Path,
    config: CogailRoleDetectorConfig | None = None,
    epochs: int = 100,
    batch_size: int = 16,
    seed: int = 0,
    train_split: str = "train",
    eval_split: str = "heldout",
    torch_threads: int = 1,
    progress: bool = True,
) -> DetectorTrainResult:
    """Train a role detector on ``train_split`` of the dataset at ``dataset_root`` and write ``output_dir``.

    The held-out ``eval_split`` is only measured (every epoch, for the curves), never used to pick weights:
    the saved detector is the last epoch's. Input statistics are the dataset's ``meta/stats.json``.
    ``torch_threads``: intra-op threads while training. One by default, as the GAIL trainer: the network
    is small, and a fixed count makes a seed give the same detector on any machine (the recurrent
    kernels' sums depend on the thread count, and the held-out accuracy of one seed moves with them).
    """
    threads = torch.get_num_threads()
    torch.set_num_threads(torch_threads)
    try:
        return _train_detector(
            dataset_root, output_dir, config, epochs, batch_size, seed, train_split, eval_split, progress
        )
    finally:
        torch.set_num_threads(threads)


def _train_detector(
    dataset_root: str | Path,
    output_dir: str | Path,
    config: CogailRoleDetectorConfig | None,
    epochs: int,
    batch_size: int,
    seed: int,
    train_split: str,
    eval_split: str,
    progress: bool,
) -> DetectorTrainResult:
    if epochs < 1 or batch_size < 1:
        raise ValueError(f"epochs and batch_size must be at least 1, got {epochs} and {batch_size}.")
    output_dir = Path(output_dir).expanduser()
    if output_dir.exists() and any(output_dir.iterdir()):
        raise FileExistsError(f"{output_dir} already exists and is not empty; choose another --output_dir.")
    root = Path(dataset_root).expanduser()
    split = load_split(root)
    if not split.get(train_split):
        raise ValueError(
            f"Dataset at {root} has no episodes in split {train_split!r}; it has {sorted(split)}."
        )
    dataset = open_dataset(root)
    config = config or CogailRoleDetectorConfig()
    set_seed(seed)
    detector = make_policy(config, ds_meta=dataset.meta)
    device = config.device
    train_set = load_role_sequences(dataset, split[train_split], config.sequence_length).to(device)
    eval_set = None
    if split.get(eval_split):
        eval_set = load_role_sequences(dataset, split[eval_split], config.sequence_length).to(device)
    _check_roles(train_set, config.n_roles, root)

    optimizer = config.get_optimizer_preset().build(detector.get_optim_params())
    generator = torch.Generator().manual_seed(seed)
    history = []
    clock = time.perf_counter()
    bar = tqdm(range(1, epochs + 1), desc="role detector", unit="epoch", disable=not progress)
    for epoch in bar:
        detector.train()
        losses = []
        for index in torch.randperm(len(train_set), generator=generator).split(batch_size):
            loss, _ = detector.forward(train_set.batch(index.to(device)))
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            losses.append(loss.detach())
        row = {"epoch": epoch, "train_loss": torch.stack(losses).mean().item()}
        row |= _epoch_metrics("train", evaluate_detector(detector, train_set))
        if eval_set is not None:
            row |= _epoch_metrics("heldout", evaluate_detector(detector, eval_set))
        history.append(row)
        bar.set_postfix(loss=f"{row['train_loss']:.3f}", heldout_acc=f"{row.get('heldout_accuracy', 0):.3f}")
    seconds = time.perf_counter() - clock

    train_eval = evaluate_detector(detector, train_set)
    heldout = evaluate_detector(detector, eval_set) if eval_set is not None else None
    report = {
        "dataset": str(root),
        "repo_id": dataset.repo_id,
        "splits": {"train": train_split, "heldout": eval_split if eval_set is not None else None},
        "detector": {
            "rnn": config.rnn,
            "hidden_dim": config.hidden_dim,
            "use_state": config.use_state,
            "sequence_length": config.sequence_length,
            "n_roles": config.n_roles,
        },
        "training": {
            "epochs": epochs,
            "batch_size": batch_size,
            "lr": config.optimizer_lr,
            "weight_decay": config.optimizer_weight_decay,
            "seed": seed,
            "torch_threads": torch.get_num_threads(),
        },
        "seconds": round(seconds, 2),
        "train": train_eval.to_dict(),
        "heldout": heldout.to_dict() if heldout is not None else None,
        "history": history,
    }

    output_dir.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{output_dir.name}.partial-", dir=output_dir.parent))
    try:
        detector.save_pretrained(staging / PRETRAINED_MODEL_DIR)
        (staging / RESULTS_FILE).write_text(json.dumps(report, indent=2) + "\n")
        plot_training_curve(history, staging / CURVE_FILE)
        if heldout is not None:
            plot_prefix_accuracy(heldout, staging / PREFIX_CURVE_FILE, train_eval)
        if output_dir.exists():
            output_dir.rmdir()
        staging.rename(output_dir)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return DetectorTrainResult(output_dir, output_dir / PRETRAINED_MODEL_DIR, heldout, train_eval)


def _epoch_metrics(prefix: str, evaluation: DetectorEvaluation) -> dict[str, float]:
    return {
        f"{prefix}_accuracy": evaluation.accuracy,
        f"{prefix}_loss": evaluation.loss,
        f"{prefix}_mean_prefix_accuracy": float(evaluation.accuracy_by_prefix.mean()),
    }


def _check_roles(sequences: RoleSequences, n_roles: int, root: Path) -> None:
    roles = sequences.roles
    if int(roles.min()) < 0 or int(roles.max()) >= n_roles:
        raise ValueError(
            f"Dataset at {root} has role labels {sorted(set(roles.tolist()))}, outside the detector's "
            f"0..{n_roles - 1}; set n_roles (--n_roles) to the dataset's number of roles."
        )
    if len(set(roles.tolist())) < 2:
        raise ValueError(
            f"The train split of the dataset at {root} holds only role {int(roles[0])}; a role detector "
            "needs episodes of every role to learn from."
        )


def _figure():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, plt, path: Path) -> None:
    partial = path.with_name(path.name + ".partial.png")
    fig.savefig(partial, dpi=120)
    plt.close(fig)
    partial.replace(path)


def plot_training_curve(history: list[dict], png_path: str | Path) -> Path:
    """Loss (left) and accuracy after the whole sequence (right) per epoch, train and held-out."""
    plt = _figure()
    epochs = [row["epoch"] for row in history]
    fig, (ax_loss, ax_acc) = plt.subplots(1, 2, figsize=(11, 4))
    for split, color in (("train", "C0"), ("heldout", "C1")):
        if f"{split}_loss" not in history[0]:
            continue
        ax_loss.plot(epochs, [row[f"{split}_loss"] for row in history], color=color, label=split)
        ax_acc.plot(epochs, [row[f"{split}_accuracy"] for row in history], color=color, label=f"{split}, end")
        ax_acc.plot(
            epochs,
            [row[f"{split}_mean_prefix_accuracy"] for row in history],
            color=color,
            ls="--",
            label=f"{split}, mean over prefixes",
        )
    ax_loss.set(xlabel="epoch", ylabel="cross-entropy (every step)", title="role detector training")
    ax_acc.set(xlabel="epoch", ylabel="role accuracy", ylim=(-0.02, 1.02))
    for ax in (ax_loss, ax_acc):
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    _save(fig, plt, Path(png_path))
    return Path(png_path)


def plot_prefix_accuracy(
    heldout: DetectorEvaluation, png_path: str | Path, train: DetectorEvaluation | None = None
) -> Path:
    """Accuracy against the number of steps read, with the target line."""
    plt = _figure()
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, evaluation, color in (("train", train, "C0"), ("held-out", heldout, "C1")):
        if evaluation is not None:
            steps = np.arange(1, len(evaluation.accuracy_by_prefix) + 1)
            ax.plot(steps, evaluation.accuracy_by_prefix, color=color, label=name)
    ax.axhline(TARGET_ACCURACY, color="0.5", ls=":", lw=1)
    ax.set(xlabel="steps read (prefix length)", ylabel="role accuracy", ylim=(-0.02, 1.02))
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    _save(fig, plt, Path(png_path))
    return Path(png_path)
