"""Every corrected move of the level, tabulated once from the rules of ``reference.correct_move``.

On the 0.1 grid one agent's corrected move depends only on (door state, position, rounded delta), so
the whole correction — ten passes, float tie-breaks included — is computed once for every case with
vectorised numpy arithmetic that repeats the reference's float64 operations, and stepping becomes one
table lookup per agent.
"""

from __future__ import annotations

import hashlib
import os
from functools import lru_cache
from pathlib import Path

import numpy as np

from cogail_lerobot.envs.fetch_quest.layout import DEFAULT_LEVEL, MAX_CORRECTIONS, Level

MAX_DELTA = 9
"""Largest rounded delta in tenths (0.9 cells)."""
N_DELTAS = 2 * MAX_DELTA + 1


def door_code(door_open: np.ndarray) -> np.ndarray:
    """Index of a door state: bit i set while door i is open."""
    return door_open[0].astype(np.int32) + 2 * door_open[1].astype(np.int32)


class _BlockGrid:
    """Blocking cells of each door state as a grid, to find the first overlap without scanning lists."""

    def __init__(self, level: Level, pad: int):
        n_doors = len(level.doors)
        self.pad = pad
        size = 10 + 2 * pad
        # rank[door_state, row, col]: reading-order rank of the blocking cell there (walls before
        # doors), or a large number where nothing blocks.
        self.rank = np.full((2**n_doors, size, size), np.iinfo(np.int32).max, dtype=np.int64)
        for state in range(2**n_doors):
            for c, r in level.walls:
                self.rank[state, r + pad, c + pad] = r * 10 + c
            for d, (c, r) in enumerate(level.doors):
                if not (state >> d) & 1:
                    self.rank[state, r + pad, c + pad] = 1000 + r * 10 + c

    def first_block(self, doors: np.ndarray, gcol: np.ndarray, grow: np.ndarray):
        """(found, col, row) of the first blocking cell that a 1x1 box at tenths (gcol, grow) overlaps."""
        c0, r0 = np.floor_divide(gcol, 10), np.floor_divide(grow, 10)
        spans_c, spans_r = (gcol % 10) != 0, (grow % 10) != 0
        best = np.full(gcol.shape, np.iinfo(np.int32).max, dtype=np.int64)
        best_c, best_r = np.zeros_like(c0), np.zeros_like(r0)
        # The four cells a box can touch, in reading order; the lowest rank wins.
        for dc, dr, valid in ((0, 0, True), (1, 0, spans_c), (0, 1, spans_r), (1, 1, spans_c & spans_r)):
            c, r = c0 + dc, r0 + dr
            rank = self.rank[doors, np.clip(r + self.pad, 0, None), np.clip(c + self.pad, 0, None)]
            better = valid & (rank < best)
            best = np.where(better, rank, best)
            best_c, best_r = np.where(better, c, best_c), np.where(better, r, best_r)
        return best < np.iinfo(np.int32).max, best_c, best_r


def _limit_axis(block: np.ndarray, pos: np.ndarray, delta: np.ndarray):
    before, after = block - 1, block + 1
    stop_before = (pos <= before) & (pos + delta > before)
    stop_after = (pos >= after) & (pos + delta < after)
    new = np.where(stop_after, np.round(after - pos, 1), delta)
    new = np.where(stop_before, np.round(before - pos, 1), new)
    return new, np.abs(new - delta)


def correct_moves(
    level: Level, doors: np.ndarray, col: np.ndarray, row: np.ndarray, dcol: np.ndarray, drow: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised ``reference.correct_move`` on integer tenths; returns the corrected deltas in tenths."""
    grid = _BlockGrid(level, pad=2)
    pos_c, pos_r = col / 10.0, row / 10.0
    # Deltas as the original holds them: float32 tenths widened to float64.
    d_c = (dcol.astype(np.float32) / np.float32(10)).astype(np.float64)
    d_r = (drow.astype(np.float32) / np.float32(10)).astype(np.float64)

    def tenths(pos, delta):
        return np.rint((pos + delta) * 10).astype(np.int64)

    # Most moves settle in one or two passes: keep working only on those still overlapping.
    todo = np.arange(col.shape[0])
    for _ in range(MAX_CORRECTIONS):
        doors_t, pc, pr, dc, dr = doors[todo], pos_c[todo], pos_r[todo], d_c[todo], d_r[todo]
        hit, bc, br = grid.first_block(doors_t, tenths(pc, dc), tenths(pr, dr))
        if not hit.all():
            todo, doors_t, pc, pr, dc, dr, bc, br = (x[hit] for x in (todo, doors_t, pc, pr, dc, dr, bc, br))
        if todo.size == 0:
            break
        dr_a, change_a = _limit_axis(br, pr, dr)
        dc_b, change_b = _limit_axis(bc, pc, dc)
        free_a = ~grid.first_block(doors_t, tenths(pc, dc), tenths(pr, dr_a))[0]
        free_b = ~grid.first_block(doors_t, tenths(pc, dc_b), tenths(pr, dr))[0]
        take_a = free_a & (~free_b | (change_a < change_b))
        neither = ~free_a & ~free_b
        d_r[todo] = np.where(take_a | neither, dr_a, dr)
        d_c[todo] = np.where(~take_a, dc_b, dc)
    # The corrected delta goes back into the float32 action; its tenths are what moves the agent.
    return (
        np.rint(d_c.astype(np.float32).astype(np.float64) * 10).astype(np.int8),
        np.rint(d_r.astype(np.float32).astype(np.float64) * 10).astype(np.int8),
    )


class MoveTable:
    """Corrected (dcol, drow) in tenths for every (door state, col, row, dcol, drow) of a level.

    ``moves[flat index]`` is the int8 pair; ``lookup`` turns batches of cases into flat indices.

    Positions cover the level's interior [1, 8] cells. The build checks that no move from a position
    clear of walls ends overlapping one, so a simulator that starts clear stays clear and in range.
    Building takes a few seconds; the table is cached on disk, keyed by the level and this module.
    """

    def __init__(self, level: Level = DEFAULT_LEVEL):
        self.lo, self.hi = 10, 10 * (10 - 2)
        n_pos = self.hi - self.lo + 1
        n_doors = 2 ** len(level.doors)
        self.shape = (n_doors, n_pos, n_pos, N_DELTAS, N_DELTAS)
        self.strides = np.array([int(np.prod(self.shape[i + 1 :])) for i in range(5)], dtype=np.int32)
        self._offset = -self.lo * (self.strides[1] + self.strides[2]) + MAX_DELTA * (
            self.strides[3] + self.strides[4]
        )
        cached = _cache_path(level)
        if cached.exists():
            self.moves = np.load(cached)
        else:
            self.moves = self._build(level)
            cached.parent.mkdir(parents=True, exist_ok=True)
            tmp = cached.with_suffix(f".{os.getpid()}.tmp.npy")
            np.save(tmp, self.moves)
            os.replace(tmp, cached)
        self._packed = np.ascontiguousarray(self.moves).view(np.int16).ravel()

    def _build(self, level: Level) -> np.ndarray:
        axes = [np.arange(self.shape[0]), *[np.arange(self.lo, self.hi + 1)] * 2]
        axes += [np.arange(-MAX_DELTA, MAX_DELTA + 1)] * 2
        doors, c, r, dc, dr = (a.ravel() for a in np.meshgrid(*axes, indexing="ij"))
        dcol, drow = correct_moves(level, doors, c, r, dc, dr)
        walls_only = _BlockGrid(level, pad=2)
        all_open = np.full_like(doors, self.shape[0] - 1)
        clear_start = ~walls_only.first_block(all_open, c, r)[0]
        clear_end = ~walls_only.first_block(all_open, c + dcol, r + drow)[0]
        if (clear_start & ~clear_end).any():
            raise RuntimeError("A corrected move ends inside a wall; the move table cannot cover this level.")
        return np.stack([dcol, drow], axis=1)

    def lookup(self, doors: np.ndarray, positions: np.ndarray, deltas: np.ndarray) -> np.ndarray:
        """Corrected deltas for agents at ``positions`` (agent, col/row, N) asking for ``deltas`` of the
        same shape, all in tenths (deltas may be integral floats), against door states ``doors`` (N,);
        returns (agent, col/row, N)."""
        s = self.strides
        flat = (deltas[:, 0] * s[3] + deltas[:, 1]).astype(np.int32)  # s[4] == 1
        flat += positions[:, 0] * s[1]
        flat += positions[:, 1] * s[2]
        flat += doors * s[0] + self._offset
        # Each (dcol, drow) int8 pair is fetched as one int16 with ``take`` (far faster than fancy
        # indexing), then split back into its two int8 halves.
        pairs = self._packed.take(flat).view(np.int8).reshape(*flat.shape, 2)
        return np.ascontiguousarray(pairs.transpose(0, 2, 1), dtype=np.int32)


def _cache_path(level: Level) -> Path:
    key = hashlib.sha256(Path(__file__).read_bytes() + repr(level).encode()).hexdigest()[:16]
    root = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "cogail_lerobot"
    return root / f"fetch_quest_moves-{key}.npy"


@lru_cache(maxsize=4)
def move_table(level: Level = DEFAULT_LEVEL) -> MoveTable:
    return MoveTable(level)
