"""Scripted two-agent demonstrators for 2D-Fetch-Quest: four strategies with human-like variation.

Strategy ``s`` says who fetches which diamond and in which order: the human fetches D(s // 2), the
robot the other one, and the role ``s % 2`` says who fetches first (0 = the human). A pocket opens only
while the partner stands on its button, so the first fetcher's partner presses, the two swap, and then
each carries its diamond to a flag: the D0 holder to (8, 8), the D1 holder to (1, 1). Both halves of
every episode thus happen on opposite sides of the level, which matters because an agent passing within
a tenth of the other's diamond would take it over.

Each agent follows a waypoint plan built once per strategy. A waypoint is drawn per episode from a box
of positions, counts as reached within a tolerance, and may wait for a gate: its door being open, or
the partner having reached one of its own waypoints. Consecutive waypoints always lie in one common
wall-free rectangle of the level (``REGIONS``), so walking straight between them meets no wall; legs
between the upper-left and lower-right parts pass through the centre. The controller is closed-loop on
the simulator's positions, so wall corrections and noise only delay it.

Per-episode variation: walking speeds, waypoint positions, optional detours, where a presser waits
before its partner needs the door, action noise on open-floor legs and random pauses. Everything an
episode draws comes from its own seed before the first step, so all episodes step together in one
batched simulator and the per-step work is a fixed number of array operations.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np

from cogail_lerobot.data.episode import Episode
from cogail_lerobot.envs.fetch_quest.layout import DEFAULT_LEVEL, MAX_STEPS
from cogail_lerobot.envs.fetch_quest.simulator import FetchQuestSim

TASK = "Fetch both diamonds and meet at opposite flags"
NUM_STRATEGIES = 4
HUMAN, ROBOT = 0, 1

SPEED_RANGE = (0.3, 0.9)
"""Per-agent walking speed of an episode, cells per step."""
NOISE_RANGE = (0.03, 0.12)
"""Per-episode standard deviation of the action noise added on open-floor legs, cells."""
PAUSE_CHANCE_RANGE = (0.0, 0.04)
"""Per-episode chance per step that an agent stops for a while."""
PAUSE_STEPS = (2, 12)
"""A pause lasts between this many steps (inclusive, exclusive)."""
DETOUR_CHANCE = 0.3
"""Chance that a leg starts with a detour to a random open spot."""
EARLY_PRESS_CHANCE = 0.4
"""Chance that a presser waits on its button rather than beside it until the partner needs the door."""

_SNAP = 0.2
"""An axis this close to its target is moved exactly, so small lateral offsets never stall a walk."""
_ADVANCE_PASSES = 4
"""Waypoints an agent may pass in one step (skipped detours are passed instantly)."""
_SKIPPED_TOL = 10_000

# Gates: what must hold before an agent leaves for a waypoint.
_OPEN, _DOOR, _PARTNER = 0, 1, 2

REGIONS = {
    "upper_left": ((10, 10), (60, 50)),
    "centre": ((30, 10), (60, 80)),
    "lower_right": ((30, 40), (80, 80)),
}
"""Wall- and door-free rectangles of agent positions, (col, row) corners in tenths of a cell."""


@dataclass(frozen=True)
class Spot:
    """A box of agent positions (col, row corners in tenths) from which an episode draws one waypoint."""

    lo: tuple[int, int]
    hi: tuple[int, int]
    tol: int = 3
    """How close (tenths, both axes) counts as reached."""
    precise: bool = False
    """No action noise on the way: corridors, buttons and flags are walked exactly."""

    @property
    def regions(self) -> frozenset[str]:
        """The ``REGIONS`` holding the whole box; walking between two spots that share one is safe."""
        return frozenset(
            name
            for name, (lo, hi) in REGIONS.items()
            if all(lo[i] <= self.lo[i] and self.hi[i] <= hi[i] for i in range(2))
        )


def _point(col: int, row: int) -> Spot:
    return Spot((col, row), (col, row), tol=0, precise=True)


HUB = Spot((40, 40), (60, 50))
"""The centre, in every region: where legs between the upper-left and lower-right parts cross."""
DETOURS = {
    "upper_left": Spot((20, 20), (50, 45)),
    "centre": Spot((35, 25), (55, 65)),
    "lower_right": Spot((40, 50), (75, 70)),
}
STARTS = (
    _point(*(10 * c for c in DEFAULT_LEVEL.human_start)),
    _point(*(10 * c for c in DEFAULT_LEVEL.robot_start)),
)
# Per pocket k (diamond k behind door k, opened by button k): where the fetcher waits for the door,
# the spot in front of the door it enters from (exactly on the corridor's column), the diamond, and the
# spot it leaves to, clear of the door so the presser may let go.
POCKET_WAIT = (Spot((65, 43), (80, 60)), Spot((10, 30), (30, 50)))
POCKET_ENTRY = (Spot((80, 40), (80, 50), tol=0, precise=True), Spot((10, 40), (10, 50), tol=0, precise=True))
POCKET_DIAMOND = (_point(80, 20), _point(10, 70))
POCKET_EXIT = POCKET_ENTRY
# Button k presses within 0.5 of (4, 1) / (6, 8); pressing spots keep 0.1 of margin inside that.
BUTTON = (Spot((37, 10), (43, 13), tol=0, precise=True), Spot((57, 77), (63, 80), tol=0, precise=True))
BUTTON_NEAR = (Spot((30, 17), (56, 30), tol=2), Spot((42, 60), (75, 70), tol=2))
FLAG_OF_DIAMOND = (_point(80, 80), _point(10, 10))


@dataclass(frozen=True)
class Waypoint:
    """One step of a plan: where to go, and what must hold before the agent leaves for it."""

    spot: Spot
    gate: int = _OPEN
    gate_arg: int = 0
    """Door index for a door gate, the partner's waypoint index for a partner gate."""
    keep: float = 1.0
    """Chance the waypoint is visited at all (detours)."""
    alt: Spot | None = None
    alt_chance: float = 0.0
    """Chance the waypoint is drawn from ``alt`` instead of ``spot``."""


class _PlanBuilder:
    """Both agents' waypoint lists of one strategy, built phase by phase so gates can name indices."""

    def __init__(self) -> None:
        self.plans: tuple[list[Waypoint], list[Waypoint]] = ([], [])
        self.at = list(STARTS)

    def go(self, agent: int, spot: Spot, gate=(_OPEN, 0), alt: Spot | None = None, alt_chance=0.0) -> int:
        """Walk to ``spot`` (maybe via a detour, via the centre when no region holds both ends).

        Every waypoint of the leg carries the gate: a partner gate never closes again once open, so
        repeating it is harmless, and the first visited waypoint of the leg is gated, detour or not.
        """
        plan, start = self.plans[agent], self.at[agent]
        shared = start.regions & spot.regions
        plan.append(Waypoint(DETOURS[min(shared or start.regions)], *gate, keep=DETOUR_CHANCE))
        if not shared:
            plan.append(Waypoint(HUB, *gate))
        plan.append(Waypoint(spot, *gate, alt=alt, alt_chance=alt_chance))
        self.at[agent] = spot
        return len(plan) - 1

    def fetch(self, agent: int, pocket: int, gate=(_OPEN, 0)) -> tuple[int, int]:
        """Fetch the diamond of ``pocket``; returns the indices of the waiting spot and the exit."""
        wait = self.go(agent, POCKET_WAIT[pocket], gate)
        plan = self.plans[agent]
        plan.append(Waypoint(POCKET_ENTRY[pocket]))
        plan.append(Waypoint(POCKET_DIAMOND[pocket], _DOOR, pocket))
        plan.append(Waypoint(POCKET_EXIT[pocket]))
        self.at[agent] = POCKET_EXIT[pocket]
        return wait, len(plan) - 1

    def press(self, agent: int, button: int, partner_waiting: int) -> None:
        """Wait by (or on) the button, step on it once the partner waits at the door, stay there."""
        self.go(agent, BUTTON_NEAR[button], alt=BUTTON[button], alt_chance=EARLY_PRESS_CHANCE)
        self.plans[agent].append(Waypoint(BUTTON[button], _PARTNER, partner_waiting))
        self.at[agent] = BUTTON[button]


def strategy_plans(strategy: int) -> tuple[list[Waypoint], list[Waypoint]]:
    """(human plan, robot plan) of a strategy."""
    human_diamond, role = divmod(strategy, 2)
    pocket = (human_diamond, 1 - human_diamond)
    first = HUMAN if role == 0 else ROBOT
    second = 1 - first
    b = _PlanBuilder()
    first_wait, first_exit = b.fetch(first, pocket[first])
    b.press(second, pocket[first], first_wait)
    second_wait, second_exit = b.fetch(second, pocket[second], gate=(_PARTNER, first_exit))
    b.press(first, pocket[second], second_wait)
    b.go(second, FLAG_OF_DIAMOND[pocket[second]])
    b.go(first, FLAG_OF_DIAMOND[pocket[first]], gate=(_PARTNER, second_exit))
    return b.plans


@cache
def _plan_tables() -> dict[str, np.ndarray]:
    """Every strategy's plans as arrays with axes (strategy, agent, waypoint[, col/row])."""
    plans = [strategy_plans(s) for s in range(NUM_STRATEGIES)]
    width = max(len(p) for pair in plans for p in pair)
    shape = (NUM_STRATEGIES, 2, width)
    t = {
        "lo": np.zeros((*shape, 2), np.int64),
        "hi": np.zeros((*shape, 2), np.int64),
        "alt_lo": np.zeros((*shape, 2), np.int64),
        "alt_hi": np.zeros((*shape, 2), np.int64),
        "alt_chance": np.zeros(shape),
        "keep": np.ones(shape),
        "tol": np.zeros(shape, np.int64),
        "precise": np.zeros(shape, bool),
        "gate": np.zeros(shape, np.int64),
        "gate_arg": np.zeros(shape, np.int64),
        "count": np.zeros(shape[:2], np.int64),
    }
    for s, pair in enumerate(plans):
        for agent, plan in enumerate(pair):
            t["count"][s, agent] = len(plan)
            for w, wp in enumerate(plan):
                alt = wp.alt or wp.spot
                t["lo"][s, agent, w], t["hi"][s, agent, w] = wp.spot.lo, wp.spot.hi
                t["alt_lo"][s, agent, w], t["alt_hi"][s, agent, w] = alt.lo, alt.hi
                t["alt_chance"][s, agent, w], t["keep"][s, agent, w] = wp.alt_chance, wp.keep
                t["tol"][s, agent, w], t["precise"][s, agent, w] = wp.spot.tol, wp.spot.precise
                t["gate"][s, agent, w], t["gate_arg"][s, agent, w] = wp.gate, wp.gate_arg
    return t


class _Draws:
    """Everything the episodes draw, stacked over episodes; each row comes from that episode's seed."""

    def __init__(self, seeds: Sequence[int], width: int, max_steps: int):
        rows = []
        for seed in seeds:
            # Separate streams, so an episode's plan does not depend on how many steps are drawn.
            plan_rng, noise_rng, pause_rng = np.random.default_rng(seed).spawn(3)
            rows.append(
                (
                    plan_rng.uniform(*SPEED_RANGE, 2),
                    plan_rng.uniform(*NOISE_RANGE),
                    plan_rng.uniform(*PAUSE_CHANCE_RANGE),
                    plan_rng.random((2, width, 2)),
                    plan_rng.random((2, width)),
                    plan_rng.random((2, width)),
                    noise_rng.standard_normal((max_steps, 2, 2)),
                    pause_rng.random((max_steps, 2)),
                    pause_rng.integers(*PAUSE_STEPS, (max_steps, 2)),
                )
            )
        cols = [np.stack(c) for c in zip(*rows, strict=True)]
        self.speed, self.noise_std, self.pause_chance, self.u_spot, self.u_alt, self.u_keep = cols[:6]
        # Per-step draws with the step axis first: (T, N, agent[, axis]).
        self.noise, self.u_pause, self.pause_len = (np.moveaxis(c, 1, 0) for c in cols[6:])


def _at(values: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """values (N, agent, W, ...) at each agent's waypoint idx (N, agent)."""
    extra = values.ndim - 3
    return np.take_along_axis(values, idx.reshape(*idx.shape, 1, *([1] * extra)), axis=2)[:, :, 0]


class _Controllers:
    """Both agents' waypoint followers for N episodes; plan state is a few (N, agent) arrays."""

    def __init__(self, strategies: np.ndarray, draws: _Draws):
        t = {k: v[strategies] for k, v in _plan_tables().items()}
        n = len(strategies)
        self.draws, self.count = draws, t["count"]
        use_alt = (draws.u_alt < t["alt_chance"])[..., None]
        lo = np.where(use_alt, t["alt_lo"], t["lo"])
        hi = np.where(use_alt, t["alt_hi"], t["hi"])
        self.target = lo + np.floor(draws.u_spot * (hi - lo + 1)).astype(np.int64)
        visited = draws.u_keep < t["keep"]
        self.tol = np.where(visited, t["tol"], _SKIPPED_TOL)
        self.gate = np.where(visited, t["gate"], _OPEN)
        self.gate_arg, self.precise = t["gate_arg"], t["precise"]
        # A skipped waypoint sits where the previous one does, so walking never heads for it.
        previous = np.broadcast_to(np.array([s.lo for s in STARTS]), (n, 2, 2))
        for w in range(self.target.shape[2]):
            self.target[:, :, w] = np.where(visited[:, :, w, None], self.target[:, :, w], previous)
            previous = self.target[:, :, w]
        self.idx = np.zeros((n, 2), np.int64)
        self.reached = np.full((n, 2), -1, np.int64)
        """Highest waypoint index each agent has reached, which partner gates test."""
        self.pause = np.zeros((n, 2), np.int64)

    def _advance(self, pos: np.ndarray, door_open: np.ndarray) -> None:
        for _ in range(_ADVANCE_PASSES):
            here = np.abs(_at(self.target, self.idx) - pos).max(axis=-1) <= _at(self.tol, self.idx)
            self.reached = np.where(here, np.maximum(self.reached, self.idx), self.reached)
            nxt = np.minimum(self.idx + 1, self.count - 1)
            gate, arg = _at(self.gate, nxt), _at(self.gate_arg, nxt)
            door = np.take_along_axis(door_open, np.where(gate == _DOOR, arg, 0), axis=1)
            partner_reached = self.reached[:, ::-1]
            open_ = (
                (gate == _OPEN) | ((gate == _DOOR) & door) | ((gate == _PARTNER) & (partner_reached >= arg))
            )
            move_on = here & (self.idx < self.count - 1) & open_
            if not move_on.any():
                break
            self.idx += move_on

    def act(self, step: int, agents: np.ndarray, door_open: np.ndarray) -> np.ndarray:
        """(N, 4) float32 joint actions from positions (agent, col/row, N) in tenths and doors (door, N)."""
        pos = agents.transpose(2, 0, 1)
        self._advance(pos, door_open.T)
        d = self.draws
        delta = (_at(self.target, self.idx) - pos) / 10.0
        dist = np.sqrt((delta**2).sum(axis=-1))
        move = delta * np.minimum(1.0, d.speed / np.maximum(dist, 1e-9))[..., None]
        move = np.where(np.abs(delta) <= _SNAP, delta, move)
        noisy = ~_at(self.precise, self.idx) & (dist > d.speed)
        move += np.where(noisy[..., None], d.noise_std[:, None, None] * d.noise[step], 0.0)
        start = (self.pause == 0) & (d.u_pause[step] < d.pause_chance[:, None])
        self.pause = np.where(start, d.pause_len[step], self.pause)
        move *= (self.pause == 0)[..., None]
        self.pause = np.maximum(self.pause - 1, 0)
        return move.reshape(len(pos), 4).astype(np.float32)


def demonstrate(strategies: Sequence[int], seeds: Sequence[int], max_steps: int = MAX_STEPS) -> list[Episode]:
    """Play one scripted episode per (strategy, seed), all in one batched simulator.

    Episode i plays ``strategies[i]`` with the variation drawn from ``np.random.default_rng(seeds[i])``,
    so the same pair always gives the same episode. An episode ends at its success or at ``max_steps``.
    """
    strategies = np.asarray(strategies).reshape(-1)
    if strategies.size and not np.issubdtype(strategies.dtype, np.integer):
        raise ValueError(f"Strategies must be integer labels 0-{NUM_STRATEGIES - 1}, got {strategies.dtype}.")
    if len(strategies) != len(seeds):
        raise ValueError(
            f"Got {len(strategies)} strategies but {len(seeds)} seeds; pass one seed per episode."
        )
    bad = strategies[(strategies < 0) | (strategies >= NUM_STRATEGIES)]
    if bad.size:
        raise ValueError(
            f"Unknown Fetch-Quest strategies {sorted(set(bad.tolist()))}; use labels 0-{NUM_STRATEGIES - 1}."
        )
    if max_steps < 1:
        raise ValueError(f"max_steps must be at least 1, got {max_steps}.")
    n = len(strategies)
    if n == 0:
        return []
    width = _plan_tables()["lo"].shape[2]
    controllers = _Controllers(strategies, _Draws(seeds, width, max_steps))
    sim = FetchQuestSim(n, max_steps=max_steps)
    states = sim.reset()
    rec_states = np.zeros((max_steps, n, states.shape[1]), np.float32)
    rec_actions = np.zeros((max_steps, n, 4), np.float32)
    length = np.full(n, max_steps)
    success = np.zeros(n, bool)
    running = np.ones(n, bool)
    for step in range(max_steps):
        actions = controllers.act(step, sim.agents, sim.door_open)
        rec_states[step], rec_actions[step] = states, actions
        result = sim.step(actions)
        ended = running & result.done
        length[ended] = step + 1
        success[ended] = result.success[ended]
        running &= ~result.done
        states = result.states
        if not running.any():
            break
    return [
        Episode(
            states=rec_states[: length[i], i].copy(),
            actions=rec_actions[: length[i], i].copy(),
            success=bool(success[i]),
            strategy=int(strategies[i]),
            role=int(strategies[i] % 2),
            task=TASK,
            source_id=int(seeds[i]),
        )
        for i in range(n)
    ]
