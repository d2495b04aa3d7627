"""How far a policy's exploration strays from the handover demonstrations, per initial-std setting.

GAIL's rollouts sample actions from the policy's Gaussian; where the noise dwarfs the expert's own
actions, the discriminator separates policy from expert at once and a gripper whose command flips sign
drops the hammer. For a checkpoint's mean on the train demonstrations' states, this samples one action
per frame with each initial std setting (the config's ``log_std_init`` / ``std_from_data`` /
``gripper_std`` rule on the dataset's action stats) and reports, for the robot's half:

- ``mean_abs``: mean |a| of the translation and rotation commands (the expert's beside it);
- ``gripper_flips``: share of consecutive frames whose sampled gripper command changes sign (the
  expert's beside it);
- ``disc_accuracy``: accuracy of a fresh least-squares discriminator (the handover's: 64 hidden, Adam
  1e-3, gradient penalty 10) telling the demonstrations' (history, action) pairs from the same histories
  with sampled actions, after each of ``--disc_epochs`` epochs. Rollouts also reach states the demos do
  not, so this is the part of the separation the action noise alone gives.

``--setting NAME:FIELD=VALUE,...`` adds a setting (fields of the policy config); the defaults compare
the original (std 1), the std from the data, and the data's std with the gripper at its own std.
Prints one line per setting and a final JSON line with every figure.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np
import torch
from lerobot.configs.policies import PreTrainedConfig
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.policies.factory import get_policy_class
from lerobot.utils.constants import ACTION

import cogail_lerobot  # noqa: F401  (registers the policy types)
from cogail_lerobot.data.expert import load_expert_data
from cogail_lerobot.data.metadata import load_metadata
from cogail_lerobot.envs.handover.state import ARM_ACTION_DIM
from cogail_lerobot.gail.discriminator import Discriminator, discriminator_loss

GRIPPER = ARM_ACTION_DIM - 1
"""Index of the gripper command within one arm's action."""
DEFAULT_SETTINGS = {
    "std_1": {"log_std_init": 0.0, "std_from_data": None, "gripper_dims": ()},
    "data_x0.5": {"std_from_data": 0.5, "gripper_dims": ()},
    "data_x0.5_gripper_0.1": {"std_from_data": 0.5, "gripper_dims": (6, 13), "gripper_std": 0.1},
}


def parse_setting(text: str) -> tuple[str, dict]:
    name, _, fields = text.partition(":")
    values = {}
    for item in filter(None, fields.split(",")):
        key, _, value = item.partition("=")
        values[key] = json.loads(value)
    if "gripper_dims" in values:
        values["gripper_dims"] = tuple(values["gripper_dims"])
    return name, values


def robot_figures(actions: np.ndarray, episode_index: np.ndarray) -> dict[str, float]:
    """Mean |a| of the robot's motion commands and the gripper sign-flip rate within episodes."""
    robot = actions[:, ARM_ACTION_DIM:]
    same_episode = episode_index[1:] == episode_index[:-1]
    flips = np.sign(robot[1:, GRIPPER]) != np.sign(robot[:-1, GRIPPER])
    return {
        "mean_abs": round(float(np.abs(robot[:, :GRIPPER]).mean()), 4),
        "gripper_flips": round(float(flips[same_episode].mean()), 4),
    }


def disc_accuracy(
    obs: torch.Tensor, expert: torch.Tensor, sampled: torch.Tensor, epochs: int, seed: int
) -> list[float]:
    """Per-epoch accuracy (on the epoch's minibatches) of a fresh ls discriminator, expert vs sampled."""
    torch.manual_seed(seed)
    disc = Discriminator(obs.shape[1], expert.shape[1], hidden=64, loss="ls")
    optimizer = torch.optim.Adam(disc.parameters(), lr=1e-3)
    generator = torch.Generator().manual_seed(seed)
    accuracy = []
    for _ in range(epochs):
        values = []
        for idx in torch.randperm(len(obs), generator=generator).split(BATCH):
            loss, info = discriminator_loss(disc, obs[idx], expert[idx], obs[idx], sampled[idx], 10.0)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            values.append(info["disc_accuracy"])
        accuracy.append(round(torch.stack(values).mean().item(), 3))
    return accuracy


BATCH = 128


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy.path", dest="policy_path", type=Path, required=True)
    parser.add_argument("--dataset.root", dest="dataset_root", type=Path, required=True)
    parser.add_argument("--setting", action="append", default=[], help="NAME:FIELD=VALUE,...")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--disc_epochs", type=int, default=5)
    args = parser.parse_args()

    settings = dict(DEFAULT_SETTINGS)
    settings.update(parse_setting(s) for s in args.setting)
    metadata = load_metadata(args.dataset_root)
    dataset = LeRobotDataset(metadata.repo_id, root=args.dataset_root, video_backend="pyav")
    config = PreTrainedConfig.from_pretrained(args.policy_path)
    config.device = "cpu"
    policy = get_policy_class(config.type).from_pretrained(args.policy_path, config=config).eval()
    train = list(metadata.split["train"])
    expert = load_expert_data(dataset, train, config.history, False)
    columns = dataset.hf_dataset.with_format("numpy", columns=["episode_index"])[:]
    episode_index = columns["episode_index"][np.isin(columns["episode_index"], train)]
    action_std = torch.as_tensor(dataset.meta.stats[ACTION]["std"], dtype=torch.float32)

    with torch.no_grad():
        human = expert.actions[:, : config.human_action_dim]
        mean = policy.model.actor(expert.obs, policy.infer_codes(expert.obs, human))
    generator = torch.Generator().manual_seed(args.seed)
    noise = torch.randn(mean.shape, generator=generator)
    results = {"expert": robot_figures(expert.actions.numpy(), episode_index)}
    print(f"expert: {results['expert']}")
    for name, fields in settings.items():
        model = policy.model
        saved = model.log_std.detach().clone()
        model.init_log_std(dataclasses.replace(config, **fields), action_std)
        std = model.log_std.detach().exp()
        model.log_std.data.copy_(saved)
        # The discriminator sees the sampled actions, the env executes them clipped to [-1, 1].
        sampled = mean + std * noise
        results[name] = robot_figures(sampled.clamp(-1.0, 1.0).numpy(), episode_index) | {
            "robot_std": [round(v, 3) for v in std[ARM_ACTION_DIM:].tolist()],
            "disc_accuracy": disc_accuracy(expert.obs, expert.actions, sampled, args.disc_epochs, args.seed),
        }
        print(f"{name}: {results[name]}")
    print(json.dumps({"policy": str(args.policy_path), "dataset": str(args.dataset_root), **results}))


if __name__ == "__main__":
    main()
