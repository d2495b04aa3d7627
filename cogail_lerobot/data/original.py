"""Read Co-GAIL's original 2D-Fetch-Quest demo files into Episodes.

One ``<id>.txt`` per demo, one line per recorded step, 14 space-separated numbers: the 10 state
entries (agents, D1, D0 positions in raw cell units, then door1_open, door0_open) and the 4-D joint
action. As Co-GAIL's loader does, consecutive duplicate lines are dropped and the action paired with
state line t is the one on line t+1, so L distinct lines give L-1 frames. The strategy label comes
from the demo id (the recipe's id groups); the role is read off the data: whoever first comes within
0.15 of a diamond fetches first.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from cogail_lerobot.data.episode import Episode
from cogail_lerobot.envs.fetch_quest.layout import (
    DEFAULT_LEVEL,
    FLAG_SEPARATION,
    PICK_RADIUS,
    STATE_DIM,
)
from cogail_lerobot.experts.fetch_quest import TASK

NUM_COLUMNS = STATE_DIM + 4
_POSITION_COLUMNS = 8
"""The first 8 state entries are positions, stored in cells (the dataset stores cells / 10)."""
_EXPECTED = f"{NUM_COLUMNS} space-separated numbers (the 10 state entries, then the 4-D joint action)"
_FLAGS = DEFAULT_LEVEL.flags.astype(np.float64)


class OriginalFormatError(ValueError):
    """A demo file does not follow the original format; the message names the file and line."""


def read_demo(path: str | Path) -> np.ndarray:
    """The distinct lines of one demo file as a (L, 14) float64 array in the file's raw units."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: demo file not found; expected one <id>.txt per demo id.")
    lines = path.read_text().splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    rows: list[list[float]] = []
    previous = None
    for number, line in enumerate(lines, start=1):
        text = line.strip()
        if not text:
            raise OriginalFormatError(
                f"{path}:{number}: blank line inside the demo (Co-GAIL's loader stops reading there); "
                f"expected {_EXPECTED}. Remove the blank line."
            )
        if text == previous:  # the recorder repeats a line while nobody moves
            continue
        previous = text
        fields = text.split()
        if len(fields) != NUM_COLUMNS:
            raise OriginalFormatError(f"{path}:{number}: found {len(fields)} values, expected {_EXPECTED}.")
        try:
            values = [float(v) for v in fields]
        except ValueError as error:
            raise OriginalFormatError(f"{path}:{number}: {error}; expected {_EXPECTED}.") from None
        bad = [c for c, v in enumerate(values) if not np.isfinite(v)]
        if bad:
            raise OriginalFormatError(
                f"{path}:{number}: non-finite value {fields[bad[0]]!r} in column {bad[0] + 1}; "
                "expected finite numbers."
            )
        rows.append(values)
    if len(rows) < 2:
        raise OriginalFormatError(
            f"{path}: {len(rows)} distinct line(s); a demo needs at least 2 (each frame takes its action "
            "from the next line)."
        )
    return np.asarray(rows, dtype=np.float64)


def demo_role(raw_states: np.ndarray) -> int | None:
    """0 if the human is first within 0.15 of a diamond, 1 if the robot is; None if neither ever is.

    Reaching one in the same frame counts for the human. ``raw_states`` is (T, 10) in raw cell units.
    """
    agents = raw_states[:, :4].reshape(-1, 2, 1, 2)
    diamonds = raw_states[:, 4:8].reshape(-1, 1, 2, 2)
    near = (np.abs(agents - diamonds) < PICK_RADIUS).all(axis=-1).any(axis=-1)  # (T, agent)
    first = [np.flatnonzero(near[:, agent])[:1] for agent in range(2)]
    if not first[0].size and not first[1].size:
        return None
    if not first[1].size:
        return 0
    if not first[0].size:
        return 1
    return int(first[1][0] < first[0][0])


def demo_success(raw_state: np.ndarray) -> bool:
    """Co-GAIL's success test on one raw (10,) state: both on flags, both holding, far apart.

    A held diamond moves with its holder, so holding reads as being within 0.15 of a diamond.
    """
    agents = raw_state[:4].reshape(2, 1, 2)
    on_flag = (np.abs(agents - _FLAGS) < PICK_RADIUS).all(axis=-1).any(axis=-1)
    holding = (np.abs(agents - raw_state[4:8].reshape(2, 2)) < PICK_RADIUS).all(axis=-1).any(axis=-1)
    apart = (np.abs(agents[0, 0] - agents[1, 0]) > FLAG_SEPARATION).all()
    return bool(on_flag.all() and holding.all() and apart)


def demo_episode(rows: np.ndarray, demo_id: int, strategy: int, path: str | Path = "") -> Episode:
    """One Episode from the distinct (L, 14) raw lines of a demo: L-1 frames."""
    raw_states = rows[:, :STATE_DIM]
    role = demo_role(raw_states)
    if role is None:
        raise OriginalFormatError(
            f"{path or f'demo {demo_id}'}: neither agent ever reaches a diamond, so its role cannot be "
            "derived; drop this id from the recipe's splits."
        )
    states = raw_states[:-1].copy()
    states[:, :_POSITION_COLUMNS] /= 10.0
    return Episode(
        states=states.astype(np.float32),
        actions=rows[1:, STATE_DIM:].astype(np.float32),
        success=demo_success(raw_states[-1]),
        strategy=strategy,
        role=role,
        task=TASK,
        source_id=demo_id,
    )


def original_episodes(
    src: Path, split_ids: Mapping[str, Sequence[int]], strategy_labels: Mapping[int, int]
) -> tuple[list[Episode], dict[str, list[int]]]:
    """Episodes for every demo id of every split (split by split) and the split over them."""
    if not src.is_dir():
        raise FileNotFoundError(f"{src}: not a folder; give the folder holding the original <id>.txt demos.")
    missing = [i for ids in split_ids.values() for i in ids if not (src / f"{i}.txt").is_file()]
    if missing:
        raise FileNotFoundError(
            f"{src}: missing demo files {', '.join(f'{i}.txt' for i in missing[:8])}"
            f"{' ...' if len(missing) > 8 else ''} ({len(missing)} of the recipe's split ids); expected "
            "one <id>.txt per id, or narrow the recipe's splits."
        )
    episodes: list[Episode] = []
    split: dict[str, list[int]] = {}
    for name, ids in split_ids.items():
        split[name] = list(range(len(episodes), len(episodes) + len(ids)))
        for demo_id in ids:
            path = src / f"{demo_id}.txt"
            episodes.append(demo_episode(read_demo(path), demo_id, strategy_labels[demo_id], path))
    return episodes, split
