"""The short form of ``cogail train``: presets and budgets expanded into LeRobot-style flags.

``cogail train policy=cogail_alpha1 env=fetch_quest budget=small seed=3`` becomes
``--policy.type=cogail_alpha1 --policy.history=10 ... --env.type=cogail_fetch
--dataset.repo_id=cogail/fetch_quest --dataset_recipe=fetch_quest ... --seed=3``. Expansions come first
and the user's own arguments last, so anything given explicitly (``key=value`` or ``--key=value``) wins.
With ``policy.path=CKPT`` (a warm start) the checkpoint's config replaces the preset's policy fields, as
``--policy.path`` does in lerobot-train; the preset then only has to name the checkpoint's type.

An env brings its own settings on top of the 2D defaults: ``env=handover`` sets the original handover
run's (least-squares discriminator, 5 BC epochs, 1.8M steps, both roles drawn per episode), lays its
64-128-128-64 actor and critic over whichever policy preset is chosen, and has budgets of its own sized
for robosuite's ~60 steps/s per worker. Order: env settings, budget, policy preset, env network sizes,
recipe, then the user's arguments.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from cogail_lerobot.envs.simulators import FETCH_QUEST, HANDOVER, TrainingEnv
from cogail_lerobot.resources import resource

POLICY_PRESETS_DIR = resource("policies")
"""The shipped policy presets: ``policies/<name>.yaml``, flat policy config fields plus ``type``."""


@dataclass(frozen=True)
class EnvPreset:
    """What ``env=<name>`` selects: the env (its ``--env.type`` and the recipe of its demonstrations) and
    how the trainer runs in it."""

    env: TrainingEnv
    budgets: dict[str, dict]
    """Budget name -> shorthands (``key: value`` as on the command line; ``dataset`` names a recipe)."""
    settings: dict = field(default_factory=dict)
    """Trainer and env settings of this env's original run, before the budget."""
    policy: dict = field(default_factory=dict)
    """Policy fields laid over every policy preset (the env's network sizes)."""


BUDGETS: dict[str, dict[str, int]] = {
    # Seconds: for tests and smoke runs. Fewer, smaller PPO / discriminator passes; same algorithm.
    "tiny": {
        "num_envs": 20,
        "steps_per_update": 400,
        "total_env_steps": 1200,
        "bc_epochs": 2,
        "disc_warmup_updates": 1,
        "disc_warmup_epochs": 5,
        "ppo_epochs": 4,
        "num_minibatches": 8,
        "save_freq": 2,
        "env_eval_freq": 2,
    },
    # A few minutes (`make demo`): the paper's update, 50 times.
    "small": {"total_env_steps": 300_000, "save_freq": 25, "env_eval_freq": 10},
    # The original 2D run: 1000 updates of 6000 steps.
    "paper": {"total_env_steps": 6_000_000, "save_freq": 100, "env_eval_freq": 30},
}
"""The 2D-Fetch-Quest budgets."""

HANDOVER_BUDGETS: dict[str, dict] = {
    # Seconds: two worker processes, 40 steps each per update, on the 4-episode tiny dataset.
    "tiny": {
        "dataset": "handover_tiny",
        "num_envs": 2,
        "steps_per_update": 80,
        "total_env_steps": 160,
        "bc_epochs": 2,
        "disc_warmup_updates": 1,
        "disc_warmup_epochs": 5,
        "ppo_epochs": 4,
        "num_minibatches": 4,
        "save_freq": 2,
        "env_eval_freq": 2,
    },
    # A few minutes on two cores: 10 updates of 1200 steps, replaying 8 held-out demos twice.
    "small": {
        "steps_per_update": 1200,
        "total_env_steps": 12_000,
        "save_freq": 5,
        "env_eval_freq": 5,
        "eval_episodes": 8,
    },
    # The original handover run: 300 updates of 6000 steps.
    "paper": {"total_env_steps": 1_800_000, "save_freq": 10, "env_eval_freq": 30},
}
"""The handover budgets (robosuite steps ~60 times a second per worker process)."""

HANDOVER_NETWORKS = [64, 128, 128, 64]

_PRESETS = (
    EnvPreset(FETCH_QUEST, budgets=BUDGETS),
    EnvPreset(
        HANDOVER,
        budgets=HANDOVER_BUDGETS,
        settings={
            "env.role": None,  # drawn per episode: the datasets demonstrate both roles
            "num_envs": 2,
            "steps_per_update": 6000,
            "total_env_steps": 1_800_000,
            "bc_epochs": 5,
            "disc_loss": "ls",
        },
        policy={"actor_hidden": HANDOVER_NETWORKS, "critic_hidden": HANDOVER_NETWORKS},
    ),
)
ENVS = {preset.env.name: preset for preset in _PRESETS}
"""``env=<name>`` -> its preset."""

DEFAULT_FLAGS = ["--policy.push_to_hub=false"]
"""Defaults that differ from lerobot-train's: nothing is pushed unless asked for (--policy.push_to_hub=true
with --policy.repo_id)."""


def available_policy_presets() -> dict[str, str]:
    """Preset name -> the head of its leading comment (up to the first colon or full stop)."""
    presets = {}
    for path in sorted(POLICY_PRESETS_DIR.glob("*.yaml")):
        comment = []
        for line in path.read_text().splitlines():
            if not line.startswith("#"):
                break
            comment.append(line.lstrip("# ").strip())
        presets[path.stem] = re.split(r": |\. ", " ".join(comment), maxsplit=1)[0]
    return presets


def load_policy_preset(name: str) -> dict:
    """The fields of ``policies/<name>.yaml`` (a path to a yaml file works too)."""
    path = Path(name).expanduser()
    if not path.is_file():
        path = POLICY_PRESETS_DIR / f"{name}.yaml"
    if not path.is_file():
        raise ValueError(
            f"Unknown policy preset {name!r}; available: {', '.join(available_policy_presets())} "
            f"(files in {POLICY_PRESETS_DIR}), or give a path to a preset yaml."
        )
    fields = yaml.safe_load(path.read_text())
    if not isinstance(fields, dict) or "type" not in fields:
        raise ValueError(f"Policy preset {path} must be a yaml mapping with a `type` and policy fields.")
    return fields


def expand_short_form(args: list[str]) -> list[str]:
    """Long-form flags for ``args``, which may mix ``key=value`` shorthands and ``--key=value`` flags."""
    from cogail_lerobot.data.recipes import load_recipe

    explicit = [arg if arg.startswith("-") else f"--{arg}" for arg in args]
    chosen = {name: flag_value(explicit, name) for name in ("policy", "env", "dataset", "budget")}
    explicit = [arg for arg in explicit if _key(arg) not in chosen]
    expanded = list(DEFAULT_FLAGS)
    env = None
    if chosen["env"] is not None:
        if chosen["env"] not in ENVS:
            raise ValueError(f"Unknown env {chosen['env']!r}; available: {', '.join(ENVS)}.")
        env = ENVS[chosen["env"]]
        expanded.append(f"--env.type={env.env.env_type}")
        expanded += _flags(env.settings)
    recipe_name = chosen["dataset"]
    if chosen["budget"] is not None:
        budgets = ENVS[FETCH_QUEST.name].budgets if env is None else env.budgets
        if chosen["budget"] not in budgets:
            raise ValueError(f"Unknown budget {chosen['budget']!r}; choose one of {', '.join(budgets)}.")
        budget = dict(budgets[chosen["budget"]])
        budget_recipe = budget.pop("dataset", None)
        recipe_name = recipe_name or budget_recipe
        expanded += _flags(budget)
    if chosen["policy"] is not None:
        fields = load_policy_preset(chosen["policy"]) | (env.policy if env is not None else {})
        warm_start = flag_value(explicit, "policy.path")
        if warm_start is None:
            expanded += _flags(fields, prefix="policy.")
        else:
            check_checkpoint_type(warm_start, fields["type"], chosen["policy"])
    if env is not None:
        recipe_name = recipe_name or env.env.recipe
    if recipe_name is not None:
        recipe = load_recipe(recipe_name)
        expanded += [f"--dataset.repo_id={recipe.repo_id}", f"--dataset_recipe={recipe_name}"]
    return expanded + explicit


def check_checkpoint_type(path: str, preset_type: str, preset: str) -> None:
    """A ``policy.path`` checkpoint replaces the preset's policy fields (LeRobot takes the whole policy
    config from the checkpoint), so it must be a policy of the preset's type."""
    config = Path(path).expanduser() / "config.json"
    if not config.is_file():
        raise FileNotFoundError(
            f"policy.path={path} is not a checkpoint (no config.json); pass a pretrained_model folder, e.g. "
            "RUN/checkpoints/best/pretrained_model."
        )
    found = json.loads(config.read_text()).get("type")
    if found != preset_type:
        raise ValueError(
            f"policy.path={path} holds a {found!r} policy but policy={preset} is {preset_type!r}; drop "
            f"policy={preset} to train the checkpoint's own type, or pass a {preset_type!r} checkpoint."
        )


def _flags(values: dict, prefix: str = "") -> list[str]:
    return [f"--{prefix}{key}={_encode(value)}" for key, value in values.items()]


def shorthands(values: dict, prefix: str = "") -> str:
    """``values`` written as the ``key=value`` shorthands that set them (for help texts)."""
    return " ".join(f"{prefix}{key}={_encode(value)}" for key, value in values.items())


def _key(flag: str) -> str:
    return flag.lstrip("-").split("=", 1)[0]


def flag_value(flags: list[str], key: str) -> str | None:
    """The value of the last ``--key=value`` among ``flags``."""
    values = [flag.split("=", 1)[1] for flag in flags if "=" in flag and _key(flag) == key]
    return values[-1] if values else None


def _encode(value) -> str:
    """A yaml value as draccus reads it on the command line (lists as JSON, booleans lower-case)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, list | dict):
        return json.dumps(value)
    return str(value)
