"""Experiment recipes: ``eval/<name>.yaml`` says which policies to train, how long, how often, and which
figure to draw from the runs.

A recipe lists ``variants`` (a label, a policy preset and extra ``cogail train`` settings) and, per
``budget``, the trainer's budget, the dataset recipe, the number of training seeds and settings that
apply to every run of that budget. Its ``kind`` names the figure builder (``reproduce.figures.KINDS``),
so a new experiment is a yaml file and, for a new kind of figure, one builder.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from cogail_lerobot.resources import resource

EXPERIMENTS_DIR = resource("eval")
"""The shipped experiment recipes (``eval/``); ``load_experiment`` resolves bare names against it."""
BUDGET_NAMES = ("tiny", "small", "medium", "paper")
"""tiny: seconds (tests); small: minutes; medium: about half an hour on a 2-core machine; paper."""
FIGURE_KINDS = ("curves", "strategy_space", "strategy_comparison", "detector_curves", "role_switch")
"""Figures an experiment can ask for (``Experiment.kind``), one builder each in ``figures.KINDS``."""
REFERENCES = ("", "scripted_replay")
"""Reference lines a curves experiment can draw (``Experiment.reference``)."""
PARTNERS = ("replay", "scripted")
"""Humans a role-switch experiment plays its robots with (``Experiment.partner``)."""


@dataclass(frozen=True)
class Variant:
    """One curve / panel of a figure: a policy preset trained with some settings."""

    label: str
    policy: str
    train: dict[str, object] = field(default_factory=dict)
    """Extra ``cogail train`` settings (``key: value``, e.g. ``policy.lambda_classifier: 0.3``)."""

    @property
    def slug(self) -> str:
        """A folder name that says what the runs of this variant are."""
        return _slug(self.policy, self.train)


@dataclass(frozen=True)
class Budget:
    """How one budget of an experiment trains."""

    budget: str
    """The trainer's budget (``cogail train budget=...``)."""
    dataset: str
    """Dataset recipe (``datasets_cfg/<name>.yaml``), built once before the runs if missing."""
    seeds: int
    """Training seeds per variant (0 .. seeds-1) unless ``--seeds`` says otherwise."""
    train: dict[str, object] = field(default_factory=dict)
    """Settings every run of this budget gets (e.g. the paper's 500 updates, evaluated every 30)."""
    partner_episodes: int = 20
    """Role switch and strategy comparison with the scripted partner: episodes per strategy label each
    checkpoint plays."""

    @property
    def slug(self) -> str:
        return _slug(self.budget, self.train)


@dataclass(frozen=True)
class Experiment:
    """The fields of an ``eval/*.yaml`` recipe."""

    name: str
    kind: str
    title: str
    variants: tuple[Variant, ...]
    budgets: dict[str, Budget]
    env: str = "fetch_quest"
    caption: str = ""
    metric: str = "replay_success"
    """Curves: the ``metrics.jsonl`` column drawn against updates."""
    reference: str = ""
    """Curves: a reference line, "scripted_replay" (the scripted demonstrator's robot replayed on the same
    held-out demos, ``evaluation.replay.scripted_reference``) or "" for none."""
    partner: str = "replay"
    """Role switch: the human, "replay" (the held-out demos open-loop) or "scripted" (the scripted
    demonstrator with noise seeds the dataset never used, reacting to the robot)."""
    path: str = ""


def available_experiments() -> dict[str, str]:
    """Experiment name -> its title, for every recipe in ``eval/``."""
    return {path.stem: load_experiment(path).title for path in sorted(EXPERIMENTS_DIR.glob("*.yaml"))}


def load_experiment(name_or_path: str | Path) -> Experiment:
    """An experiment by name (``eval/<name>.yaml``) or by path to a yaml file."""
    path = Path(name_or_path).expanduser()
    if not path.is_file():
        path = EXPERIMENTS_DIR / f"{name_or_path}.yaml"
    if not path.is_file():
        names = ", ".join(p.stem for p in sorted(EXPERIMENTS_DIR.glob("*.yaml")))
        raise FileNotFoundError(
            f"Unknown experiment {str(name_or_path)!r}; available: {names} (files in {EXPERIMENTS_DIR}), or "
            "give the path to an experiment yaml."
        )
    raw = yaml.safe_load(path.read_text())
    where = f"Experiment {path}"
    if not isinstance(raw, dict):
        raise ValueError(f"{where} must be a yaml mapping, got {type(raw).__name__}.")
    fields = {f.name for f in dataclasses.fields(Experiment)} - {"path"}
    _check_keys(raw, fields, {"name", "kind", "title", "variants", "budgets"}, where)
    if raw["kind"] not in FIGURE_KINDS:
        raise ValueError(f"{where}: kind must be one of {sorted(FIGURE_KINDS)}, got {raw['kind']!r}.")
    if raw.get("reference", "") not in REFERENCES:
        raise ValueError(f"{where}: reference must be one of {REFERENCES}, got {raw['reference']!r}.")
    if raw.get("partner", "replay") not in PARTNERS:
        raise ValueError(f"{where}: partner must be one of {PARTNERS}, got {raw['partner']!r}.")
    variants = raw["variants"]
    if not isinstance(variants, list) or not variants:
        raise ValueError(f"{where}: variants must be a non-empty list of {{label, policy[, train]}}.")
    for variant in variants:
        _check_keys(variant, {"label", "policy", "train"}, {"label", "policy"}, f"{where}, a variant")
    labels = [v["label"] for v in variants]
    if len(set(labels)) != len(labels):
        raise ValueError(f"{where}: variant labels must differ, got {labels}.")
    budgets = raw["budgets"]
    if not isinstance(budgets, dict) or not budgets or not set(budgets) <= set(BUDGET_NAMES):
        raise ValueError(f"{where}: budgets must map some of {BUDGET_NAMES} to settings, got {budgets!r}.")
    for name, budget in budgets.items():
        _check_keys(
            budget,
            {"budget", "dataset", "seeds", "train", "partner_episodes"},
            {"budget", "dataset", "seeds"},
            f"{where}, budget {name}",
        )
        for key in ("seeds", "partner_episodes"):
            value = budget.get(key, 1)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{where}, budget {name}: {key} must be a positive integer, got {value!r}.")
    return Experiment(
        **{k: v for k, v in raw.items() if k not in ("variants", "budgets")},
        variants=tuple(Variant(v["label"], v["policy"], dict(v.get("train") or {})) for v in variants),
        budgets={
            name: Budget(
                b["budget"],
                b["dataset"],
                b["seeds"],
                dict(b.get("train") or {}),
                b.get("partner_episodes", Budget.partner_episodes),
            )
            for name, b in budgets.items()
        },
        path=str(path),
    )


def _check_keys(raw: object, allowed: set[str], required: set[str], where: str) -> None:
    if not isinstance(raw, dict):
        raise ValueError(f"{where} must be a mapping of fields, got {raw!r}.")
    unknown, missing = sorted(set(raw) - allowed), sorted(required - set(raw))
    if unknown:
        raise ValueError(f"{where}: unknown fields {unknown}; allowed: {sorted(allowed)}.")
    if missing:
        raise ValueError(f"{where}: missing required fields {missing}.")


def _slug(head: str, settings: dict[str, object]) -> str:
    parts = [head] + [f"{key}={value}" for key, value in sorted(settings.items())]
    return re.sub(r"[^A-Za-z0-9._=+-]", "_", "+".join(parts))
