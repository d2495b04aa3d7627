"""Dataset recipes: a small yaml file says where the demonstrations come from, how many, and the split.

A recipe is looked up by name in the shipped ``datasets_cfg/`` folder or given as a path. Three
sources exist:

- ``scripted``: the project's Fetch-Quest demonstrators (``cogail_lerobot.experts.fetch_quest``), with
  ``episodes`` giving per-strategy counts for each split. Only successful demonstrations are kept: a
  failed one is dropped and replaced by the split's next seed, and the drops are recorded.
- ``handover_scripted``: the robosuite handover demonstrators (``cogail_lerobot.experts.handover``),
  likewise, with every per-strategy count played once in each of the recipe's ``roles``; the
  demonstrations run in a process pool, one worker per core. ``perturbation`` names the splits whose
  demonstrations are pushed now and then while recording the demonstrator's clean actions (DART-style
  data that teaches recovery; ``experts.handover.Perturbation``); the other splits are played clean.
- ``original``: Co-GAIL's own demo files (``cogail_lerobot.data.original``), with ``splits`` giving
  inclusive demo-id ranges and ``strategy_groups`` the label of each id range.
"""

from __future__ import annotations

import dataclasses
import os
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils import constants

from cogail_lerobot.data.episode import Episode
from cogail_lerobot.data.metadata import load_metadata
from cogail_lerobot.data.writer import write_dataset
from cogail_lerobot.envs.fetch_quest.layout import ACTION_NAMES, MAX_STEPS, STATE_NAMES
from cogail_lerobot.resources import resource

RECIPES_DIR = resource("datasets_cfg")
"""The shipped recipe folder (``datasets_cfg/``); ``load_recipe`` resolves bare names against it."""
SOURCES = ("scripted", "original", "handover_scripted")
SCRIPTED_SOURCES = ("scripted", "handover_scripted")
SEED_BLOCK = 1_000_000
"""Seeds one split of a scripted recipe may use: split i of a recipe with seed s draws its seeds from
[(s * MAX_SPLITS + i) * SEED_BLOCK, ... + SEED_BLOCK), so splits and recipe seeds never share one."""
MAX_SPLITS = 8
MAX_REPLACEMENT_ROUNDS = 20
"""A strategy whose demonstrations still fail after this many rounds of replacements is an error."""


@dataclass
class Recipe:
    """How to build one dataset (the fields of a ``datasets_cfg/*.yaml`` file)."""

    name: str
    repo_id: str
    source: str
    """``scripted`` / ``handover_scripted`` (the project's demonstrators) or ``original`` (Co-GAIL's
    demo files)."""
    fps: int = 10
    seed: int = 0
    """Scripted: base of the demonstration seeds (see ``SEED_BLOCK``)."""
    max_steps: int = MAX_STEPS
    """Scripted: step cap of one demonstration."""
    episodes: dict[str, list[int]] = field(default_factory=dict)
    """Scripted: split name -> episode count per strategy label (index = label); for the handover, per
    strategy label and role."""
    roles: list[int] = field(default_factory=list)
    """Handover: the roles every count of ``episodes`` is played in (0 = the human gives, 1 = the robot)."""
    controller: str | None = None
    """Handover: the arms' controller, ``osc`` (robosuite's OSC_POSE) or ``osc_held`` (the default,
    ``envs.handover.DEFAULT_CONTROLLER``). The built dataset's provenance records it, and training and
    replay on the dataset run it (``TrainingEnv.for_dataset``)."""
    perturbation: dict[str, dict] = field(default_factory=dict)
    """Handover: split name -> ``{rate, scale, steps}`` of the pushes its demonstrations execute but do not
    record (``experts.handover.Perturbation``); splits not named are played unperturbed."""
    src: str | None = None
    """Original: folder holding the ``<id>.txt`` demo files (relative paths: to the working directory)."""
    splits: dict[str, list[list[int]]] = field(default_factory=dict)
    """Original: split name -> inclusive [first, last] demo-id ranges."""
    strategy_groups: list[dict] = field(default_factory=list)
    """Original: ``{"ids": [first, last], "label": int}`` per id range; every split id needs one."""
    path: str | None = None
    """Where the recipe was read from (set by ``load_recipe``)."""

    def __post_init__(self) -> None:
        if self.source not in SOURCES:
            raise ValueError(f"Recipe {self.name!r}: source must be one of {SOURCES}, got {self.source!r}.")
        if self.fps <= 0:
            raise ValueError(f"Recipe {self.name!r}: fps must be positive, got {self.fps}.")
        if self.roles and self.source != "handover_scripted":
            raise ValueError(
                f"Recipe {self.name!r}: 'roles' applies to handover_scripted recipes only; a {self.source} "
                "recipe's role labels come from its strategies or its data."
            )
        if self.controller is not None and self.source != "handover_scripted":
            raise ValueError(
                f"Recipe {self.name!r}: 'controller' applies to handover_scripted recipes only (the arms' "
                f"controller); a {self.source} recipe has none."
            )
        if self.perturbation and self.source != "handover_scripted":
            raise ValueError(
                f"Recipe {self.name!r}: 'perturbation' applies to handover_scripted recipes only, got a "
                f"{self.source} recipe."
            )
        if self.source in SCRIPTED_SOURCES:
            self._check_scripted()
        else:
            self._check_original()

    def _check_scripted(self) -> None:
        if self.source == "handover_scripted":
            from cogail_lerobot.envs.handover import CONTROLLERS, DEFAULT_CONTROLLER, FPS
            from cogail_lerobot.experts.handover import NUM_STRATEGIES

            if self.controller is None:
                self.controller = DEFAULT_CONTROLLER  # recorded as such in the dataset's provenance
            if self.controller not in CONTROLLERS:
                raise ValueError(
                    f"Recipe {self.name!r}: controller must be one of {CONTROLLERS} (robosuite's OSC_POSE, "
                    f"or its matrices held over each control step), got {self.controller!r}."
                )

            if self.fps != FPS:
                raise ValueError(
                    f"Recipe {self.name!r}: the handover's arms run at {FPS} Hz, so its fps must be {FPS}; "
                    f"got {self.fps}."
                )
            if not self.roles or not set(self.roles) <= {0, 1} or len(set(self.roles)) != len(self.roles):
                raise ValueError(
                    f"Recipe {self.name!r}: roles must list distinct roles out of 0 (the human gives) and 1 "
                    f"(the robot gives), e.g. [0, 1]; got {self.roles}."
                )
        else:
            from cogail_lerobot.experts.fetch_quest import NUM_STRATEGIES

        if not self.episodes:
            raise ValueError(f"Recipe {self.name!r}: a scripted recipe needs 'episodes' (counts per split).")
        if len(self.episodes) > MAX_SPLITS:
            raise ValueError(f"Recipe {self.name!r}: at most {MAX_SPLITS} splits, got {len(self.episodes)}.")
        for split, counts in self.episodes.items():
            if (
                not isinstance(counts, list)
                or len(counts) != NUM_STRATEGIES
                or not all(isinstance(c, int) and c >= 0 for c in counts)
            ):
                raise ValueError(
                    f"Recipe {self.name!r}: episodes.{split} must list {NUM_STRATEGIES} non-negative "
                    f"counts, one per strategy label; got {counts}."
                )
        unknown = sorted(set(self.perturbation) - set(self.episodes))
        if unknown:
            raise ValueError(
                f"Recipe {self.name!r}: perturbation names splits {unknown} that episodes does not have; "
                f"use some of {sorted(self.episodes)}."
            )
        for split in self.perturbation:
            self.split_perturbation(split)
        if sum(sum(c) for c in self.episodes.values()) == 0:
            raise ValueError(f"Recipe {self.name!r}: episodes asks for no episodes at all.")
        if self.max_steps < 1:
            raise ValueError(f"Recipe {self.name!r}: max_steps must be at least 1, got {self.max_steps}.")

    def split_perturbation(self, split: str):
        """Handover: the ``Perturbation`` of ``split``'s demonstrations, or None where it is played clean."""
        from cogail_lerobot.experts.handover import Perturbation

        fields = self.perturbation.get(split)
        if fields is None:
            return None
        keys = {f.name for f in dataclasses.fields(Perturbation)}
        if not isinstance(fields, dict) or set(fields) != keys:
            raise ValueError(
                f"Recipe {self.name!r}: perturbation.{split} must give exactly {sorted(keys)}, e.g. "
                f"{{rate: 0.02, scale: 0.5, steps: 6}}; got {fields!r}."
            )
        try:
            return Perturbation(**fields)
        except ValueError as error:
            raise ValueError(f"Recipe {self.name!r}: perturbation.{split}: {error}") from None

    def _check_original(self) -> None:
        if not self.splits:
            raise ValueError(f"Recipe {self.name!r}: an original recipe needs 'splits' (demo-id ranges).")
        owner: dict[int, str] = {}
        for split, ranges in self.splits.items():
            for ids in ranges:
                for i in _id_range(ids, f"splits.{split}", self.name):
                    if i in owner:
                        raise ValueError(
                            f"Recipe {self.name!r}: demo id {i} is in both splits {owner[i]!r} and {split!r}."
                        )
                    owner[i] = split
        labels = self.strategy_labels()
        unlabelled = sorted(set(owner) - set(labels))
        if unlabelled:
            raise ValueError(
                f"Recipe {self.name!r}: demo ids {unlabelled[:5]} have no strategy label; add an entry "
                "{ids: [first, last], label: N} covering them to strategy_groups."
            )

    def strategy_labels(self) -> dict[int, int]:
        """Original: demo id -> strategy label, from ``strategy_groups``."""
        labels: dict[int, int] = {}
        for group in self.strategy_groups:
            if set(group) != {"ids", "label"}:
                raise ValueError(
                    f"Recipe {self.name!r}: each strategy_groups entry is {{ids: [first, last], label: N}}, "
                    f"got {group}."
                )
            for i in _id_range(group["ids"], "strategy_groups", self.name):
                if i in labels:
                    raise ValueError(f"Recipe {self.name!r}: demo id {i} is in two strategy_groups.")
                labels[i] = int(group["label"])
        return labels

    def split_ids(self) -> dict[str, list[int]]:
        """Original: demo ids of each split, in the order the ranges list them."""
        return {
            split: [i for ids in ranges for i in _id_range(ids, f"splits.{split}", self.name)]
            for split, ranges in self.splits.items()
        }


def available_recipes() -> list[str]:
    return sorted(p.stem for p in RECIPES_DIR.glob("*.yaml"))


def load_recipe(name_or_path: str | Path) -> Recipe:
    """A recipe by name (``datasets_cfg/<name>.yaml``) or by path to a yaml file."""
    path = Path(name_or_path).expanduser()
    if not path.is_file():
        if path.suffix or len(path.parts) > 1:
            raise FileNotFoundError(f"Recipe file {path} not found.")
        path = RECIPES_DIR / f"{name_or_path}.yaml"
        if not path.is_file():
            raise FileNotFoundError(
                f"Unknown dataset recipe {str(name_or_path)!r}; available: {', '.join(available_recipes())} "
                "(or give the path to a recipe yaml)."
            )
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise ValueError(f"Recipe {path} is not valid yaml: {error}".replace("\n", " ")) from None
    if not isinstance(raw, dict):
        raise ValueError(f"Recipe {path} must be a yaml mapping of fields, got {type(raw).__name__}.")
    known = {f.name for f in dataclasses.fields(Recipe)} - {"path"}
    unknown = sorted(set(raw) - known)
    if unknown:
        raise ValueError(f"Recipe {path}: unknown fields {unknown}; allowed: {sorted(known)}.")
    missing = sorted({"name", "repo_id", "source"} - set(raw))
    if missing:
        raise ValueError(f"Recipe {path}: missing required fields {missing}.")
    return Recipe(**raw, path=str(path))


def default_root(repo_id: str) -> Path:
    """Where LeRobot looks for a local dataset: ``$HF_LEROBOT_HOME/<repo_id>``.

    LeRobot reads ``HF_LEROBOT_HOME`` once at import; reading it again here lets a caller (or a test)
    that sets it later still get the place it names.
    """
    home = os.environ.get("HF_LEROBOT_HOME")
    return (Path(home).expanduser() if home else constants.HF_LEROBOT_HOME) / repo_id


def build_if_missing(
    recipe: Recipe, root: str | Path, repo_id: str | None = None, progress: bool = True
) -> Path:
    """``root``, holding the recipe's dataset: built there first, saying so, when no dataset is there."""
    root = Path(root).expanduser()
    if not (root / "meta" / "info.json").is_file():
        repo_id = repo_id or recipe.repo_id
        print(f"Dataset {repo_id!r} not found at {root}: building it from recipe {recipe.name!r} first.")
        build_dataset(recipe, root=root, repo_id=repo_id, progress=progress)
    return root


def build_dataset(
    recipe: Recipe,
    root: str | Path | None = None,
    repo_id: str | None = None,
    overwrite: bool = False,
    progress: bool = True,
    workers: int | None = None,
) -> LeRobotDataset:
    """Build the recipe's dataset at ``root`` (default: LeRobot's place for ``repo_id``).

    ``workers``: processes playing handover demonstrations (default: one per core)."""
    repo_id = repo_id or recipe.repo_id
    root = Path(root).expanduser() if root is not None else default_root(repo_id)
    provenance = {"recipe": dataclasses.asdict(recipe)}
    state_names, action_names, robot_type = STATE_NAMES, ACTION_NAMES, "cogail_fetch_quest"
    if recipe.source == "scripted":
        episodes, split, dropped = _scripted_episodes(recipe)
        provenance["dropped"] = dropped
    elif recipe.source == "handover_scripted":
        from cogail_lerobot.envs.handover import state

        episodes, split, dropped, failures = _handover_episodes(recipe, progress, workers)
        provenance["dropped"], provenance["failures"] = dropped, failures
        state_names, action_names, robot_type = state.STATE_NAMES, state.ACTION_NAMES, "cogail_handover_panda"
    else:
        from cogail_lerobot.data.original import original_episodes

        if recipe.src is None:
            raise ValueError(
                f"Recipe {recipe.name!r} has no 'src': give the folder of the original <id>.txt demo files "
                "(`cogail dataset convert-original SRC_DIR --root DIR`)."
            )
        episodes, split = original_episodes(
            Path(recipe.src).expanduser(), recipe.split_ids(), recipe.strategy_labels()
        )
    return write_dataset(
        episodes,
        root=root,
        repo_id=repo_id,
        fps=recipe.fps,
        split=split,
        state_names=state_names,
        action_names=action_names,
        robot_type=robot_type,
        overwrite=overwrite,
        provenance=provenance,
        progress=progress,
    )


def _scripted_episodes(recipe: Recipe) -> tuple[list[Episode], dict[str, list[int]], dict[str, list[int]]]:
    """Successful Fetch-Quest demonstrations for every (split, strategy) slot; failures are replaced.

    Returns the episodes (split by split, strategy by strategy), the split, and the number of dropped
    demonstrations per split and strategy.
    """
    from cogail_lerobot.experts import fetch_quest

    slots = [
        (split, strategy)
        for split, counts in recipe.episodes.items()
        for strategy, count in enumerate(counts)
        for _ in range(count)
    ]

    def play(chosen: list[tuple[str, int]], seeds: list[int]) -> list[Episode]:
        return fetch_quest.demonstrate(
            [strategy for _, strategy in chosen], seeds, max_steps=recipe.max_steps
        )

    filled, dropped_slots, _ = _fill_slots(recipe, slots, play, "(split, strategy)")
    dropped = {
        split: [dropped_slots[split, strategy] for strategy in range(len(counts))]
        for split, counts in recipe.episodes.items()
    }
    return filled, _split_of(recipe, slots), dropped


def _handover_episodes(
    recipe: Recipe, progress: bool, workers: int | None
) -> tuple[list[Episode], dict[str, list[int]], dict[str, list[list[int]]], dict[str, int]]:
    """Successful handover demonstrations for every (split, role, strategy) slot; failures are replaced.

    Returns the episodes (split by split, role by role, strategy by strategy), the split, the dropped
    demonstrations per split, role and strategy, and the dropped ones per cause.
    """
    from cogail_lerobot.experts import handover

    slots = [
        (split, (role, strategy))
        for split, counts in recipe.episodes.items()
        for role in recipe.roles
        for strategy, count in enumerate(counts)
        for _ in range(count)
    ]

    def play(chosen: list[tuple[str, tuple[int, int]]], seeds: list[int]) -> list[Episode]:
        # One batch per perturbation (clean recipes: one batch), so the pool plays as many at once as it can.
        perturbations = [recipe.split_perturbation(split) for split, _ in chosen]
        episodes: list[Episode | None] = [None] * len(chosen)
        for perturbation in dict.fromkeys(perturbations):
            indices = [i for i, p in enumerate(perturbations) if p == perturbation]
            roles, strategies = zip(*(chosen[i][1] for i in indices), strict=True)
            played = handover.demonstrate(
                strategies,
                roles,
                [seeds[i] for i in indices],
                max_steps=recipe.max_steps,
                workers=workers,
                progress=progress,
                perturbation=perturbation,
                controller=recipe.controller,
            )
            for i, episode in zip(indices, played, strict=True):
                episodes[i] = episode
        return episodes

    filled, dropped_slots, causes = _fill_slots(recipe, slots, play, "(split, (role, strategy))")
    dropped = {
        split: [[dropped_slots[split, (role, s)] for s in range(len(counts))] for role in recipe.roles]
        for split, counts in recipe.episodes.items()
    }
    return filled, _split_of(recipe, slots), dropped, dict(sorted(causes.items()))


def _fill_slots(
    recipe: Recipe, slots: list[tuple], play: Callable[[list, list[int]], list[Episode]], slot_name: str
) -> tuple[list[Episode], Counter, Counter]:
    """Play every (split, key) slot, replaying failed ones with the split's next seeds.

    ``play`` gets the (split, key) slots to play and one seed for each.

    Returns the successful episode of every slot, the failures per slot and per cause
    (``episode.extra["failure"]`` where the demonstrator says why).
    """
    split_names = list(recipe.episodes)
    next_seed = {s: (recipe.seed * MAX_SPLITS + i) * SEED_BLOCK for i, s in enumerate(split_names)}
    dropped: Counter = Counter()
    causes: Counter = Counter()
    filled: list[Episode | None] = [None] * len(slots)
    pending = list(range(len(slots)))
    for _ in range(MAX_REPLACEMENT_ROUNDS):
        seeds = []
        for slot in pending:
            split = slots[slot][0]
            seeds.append(next_seed[split])
            next_seed[split] += 1
        episodes = play([slots[s] for s in pending], seeds)
        still = []
        for slot, episode in zip(pending, episodes, strict=True):
            if episode.success:
                filled[slot] = episode
            else:
                dropped[slots[slot]] += 1
                causes[str(episode.extra.get("failure", "failed"))] += 1
                still.append(slot)
        pending = still
        if not pending:
            break
    if pending:
        missing = Counter(slots[s] for s in pending)
        raise RuntimeError(
            f"Recipe {recipe.name!r}: the demonstrator kept failing for {slot_name} "
            f"{dict(missing)} after {MAX_REPLACEMENT_ROUNDS} rounds of new seeds; raise max_steps or "
            "lower those counts."
        )
    return filled, dropped, causes


def _split_of(recipe: Recipe, slots: list[tuple]) -> dict[str, list[int]]:
    split: dict[str, list[int]] = {s: [] for s in recipe.episodes}
    for index, (name, _) in enumerate(slots):
        split[name].append(index)
    return split


def summarize(root: str | Path) -> str:
    """A human-readable summary of a cogail dataset: per split counts, labels, lengths, success."""
    root = Path(root).expanduser()
    meta = load_metadata(root)
    info = LeRobotDatasetMetadata(meta.repo_id, root=root)
    lengths = np.asarray(info.episodes["length"]) if info.total_episodes else np.zeros(0, np.int64)
    recipe = meta.recipe
    source = f"{recipe.get('source')} recipe {recipe.get('name')!r}" if recipe else "unknown source"
    lines = [
        f"{meta.repo_id} at {root}",
        f"  {info.total_episodes} episodes, {info.total_frames} frames, {info.fps} fps, from the {source}",
        f"  {'split':<10}{'episodes':>9}{'frames':>8}{'mean len':>10}{'success':>9}  "
        f"{'per strategy':<22}per role",
    ]
    groups = {name: list(indices) for name, indices in meta.split.items()}
    if len(groups) > 1:
        groups["all"] = [r.episode_index for r in meta.episodes]
    for name, indices in groups.items():
        chosen = [meta.records[i] for i in indices]
        n = len(chosen)
        frames = int(lengths[indices].sum()) if n else 0
        mean = frames / n if n else 0.0
        success = sum(r.success for r in chosen) / n if n else 0.0
        per_strategy = " ".join(f"{k}:{v}" for k, v in sorted(Counter(r.strategy for r in chosen).items()))
        per_role = " ".join(f"{k}:{v}" for k, v in sorted(Counter(r.role for r in chosen).items()))
        lines.append(
            f"  {name:<10}{n:>9}{frames:>8}{mean:>10.1f}{success:>9.0%}  {per_strategy:<22}{per_role}"
        )
    dropped = meta.provenance.get("dropped")
    if dropped is not None:
        counts = ", ".join(f"{split} {int(np.sum(per))}" for split, per in dropped.items())
        lines.append(f"  failed demonstrations dropped and replaced by the next seed: {counts}")
    failures = meta.provenance.get("failures")
    if failures:
        causes = ", ".join(f"{cause} {count}" for cause, count in failures.items())
        lines.append(f"  dropped demonstrations by cause: {causes}")
    return "\n".join(lines)


def _id_range(ids, where: str, recipe: str) -> range:
    if not (isinstance(ids, list | tuple) and len(ids) == 2 and all(isinstance(i, int) for i in ids)):
        raise ValueError(f"Recipe {recipe!r}: {where} entries are [first, last] id pairs, got {ids!r}.")
    first, last = ids
    if not 0 <= first <= last:
        raise ValueError(f"Recipe {recipe!r}: {where} range {ids} needs 0 <= first <= last.")
    return range(first, last + 1)
