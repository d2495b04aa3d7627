"""Scripted two-agent demonstrators for 2D-Fetch-Quest: four strategies with human-like variation.

Strategy ``s`` says who fetches which diamond and in which order: the human fetches D(s // 2), the
robot the other one, and the role ``s % 2`` says who fetches first (0 = the human). A pocket opens only
while the partner stands on its button, so the first fetcher's partner presses, the two swap, and then
each carries its diamond to a flag: the D0 holder to (8, 8), the D1 holder to (1, 1). Both halves of
every episode thus happen on opposite sides of the level, which matters because an agent passing within
a tenth of the other's diamond would take it over.

Each agent follows a waypoint plan built once per strategy. A waypoint is drawn per episode from a box
of positions, counts as reached within a tolerance, and may wait for a gate: its door being open, the
partner waiting at a door, or the partner having left a pocket with its diamond. Consecutive waypoints
always lie in one common wall-free rectangle of the level (``REGIONS``), so walking straight between
them meets no wall; legs between the upper-left and lower-right parts pass through the centre. The
controller is closed-loop on the simulator's positions, so wall corrections and noise only delay it.

Two ways to read the partner gates share that controller. ``demonstrate`` plays both agents and tests
each partner gate on the partner's own plan (it has reached the waypoint of that event), which is how
the datasets were made. ``ScriptedHuman`` (and ``ScriptedRobot``) play one agent beside anything that
plays the other, a policy included, and test the same gates on the game state instead: where the
partner stands and which diamond it holds.

Per-episode variation: walking speeds, waypoint positions, optional detours, where a presser waits
before its partner needs the door, action noise on open-floor legs and random pauses. Everything an
episode draws comes from its own seed before the first step, so all episodes step together in one
batched simulator and the per-step work is a fixed number of array operations.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np

from cogail_lerobot.data.episode import Episode
from cogail_lerobot.envs.fetch_quest.layout import DEFAULT_LEVEL, MAX_STEPS, TASK
from cogail_lerobot.envs.fetch_quest.simulator import FetchQuestSim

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

# Gates: what must hold before an agent leaves for a waypoint. The partner gates name a pocket: the
# partner waits at (or is already in) its door, or has left it holding its diamond.
_OPEN, _DOOR, _PARTNER_AT_DOOR, _PARTNER_OUT = 0, 1, 2, 3
_Gate = tuple[int, int, int]
"""(kind, pocket, the partner's waypoint index of the same event in the partner's own plan)."""
_OPEN_GATE: _Gate = (_OPEN, 0, 0)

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
POCKET_CELLS = np.stack([DEFAULT_LEVEL.doors, DEFAULT_LEVEL.diamonds], axis=1) * 10
"""(pocket, door/diamond cell, col/row) in tenths: an agent overlapping either is inside pocket k."""


@dataclass(frozen=True)
class Waypoint:
    """One step of a plan: where to go, and what must hold before the agent leaves for it."""

    spot: Spot
    gate: int = _OPEN
    pocket: int = 0
    """The pocket the gate is about: whose door must be open, or where the partner must be."""
    partner_waypoint: int = 0
    """For a partner gate, the partner's waypoint whose reaching is the same event in its own plan."""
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

    def go(
        self, agent: int, spot: Spot, gate: _Gate = _OPEN_GATE, alt: Spot | None = None, alt_chance=0.0
    ) -> int:
        """Walk to ``spot`` (maybe via a detour, via the centre when no region holds both ends).

        Every waypoint of the leg carries the gate: a leg's partner gate (the partner has left a pocket
        with its diamond) never closes again once open, as diamonds are never dropped, so repeating it
        is harmless, and the first visited waypoint of the leg is gated, detour or not.
        """
        plan, start = self.plans[agent], self.at[agent]
        shared = start.regions & spot.regions
        plan.append(Waypoint(DETOURS[min(shared or start.regions)], *gate, keep=DETOUR_CHANCE))
        if not shared:
            plan.append(Waypoint(HUB, *gate))
        plan.append(Waypoint(spot, *gate, alt=alt, alt_chance=alt_chance))
        self.at[agent] = spot
        return len(plan) - 1

    def fetch(self, agent: int, pocket: int, gate: _Gate = _OPEN_GATE) -> tuple[int, int]:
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
        self.plans[agent].append(Waypoint(BUTTON[button], _PARTNER_AT_DOOR, button, partner_waiting))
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
    second_wait, second_exit = b.fetch(second, pocket[second], gate=(_PARTNER_OUT, pocket[first], first_exit))
    b.press(first, pocket[second], second_wait)
    b.go(second, FLAG_OF_DIAMOND[pocket[second]])
    b.go(first, FLAG_OF_DIAMOND[pocket[first]], gate=(_PARTNER_OUT, pocket[second], second_exit))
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
        "pocket": np.zeros(shape, np.int64),
        "partner_waypoint": np.zeros(shape, np.int64),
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
                t["gate"][s, agent, w], t["pocket"][s, agent, w] = wp.gate, wp.pocket
                t["partner_waypoint"][s, agent, w] = wp.partner_waypoint
    return t


def _draws(seeds: Sequence[int], width: int, horizon: int) -> dict[str, np.ndarray]:
    """Everything the episodes draw, stacked over episodes (axis 0), both agents always.

    Each row comes from that episode's seed alone, so one agent's draws are the same whether it plays
    beside its scripted partner or alone."""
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
                noise_rng.standard_normal((horizon, 2, 2)),
                pause_rng.random((horizon, 2)),
                pause_rng.integers(*PAUSE_STEPS, (horizon, 2)),
            )
        )
    return {name: np.stack(column) for name, column in zip(_DRAWN, zip(*rows, strict=True), strict=True)}


_DRAWN = ("speed", "noise_std", "pause_chance", "u_spot", "u_alt", "u_keep", "noise", "u_pause", "pause_len")


def _at(values: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """values (N, agent, W, ...) at each agent's waypoint idx (N, agent)."""
    extra = values.ndim - 3
    return np.take_along_axis(values, idx.reshape(*idx.shape, 1, *([1] * extra)), axis=2)[:, :, 0]


PartnerReady = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
"""(gate kind, pocket, waypoint index), each (N, agent), -> (N, agent) bool: does the partner gate hold."""


class _Followers:
    """Waypoint followers of some agents (both, or one) for N episodes; plan state is (N, agent) arrays.

    Every array attribute has the episode axis first, so episodes can be restarted row by row.
    """

    def __init__(self, agents: Sequence[int], strategies: np.ndarray, seeds: Sequence[int], horizon: int):
        self.agents = list(agents)
        width = _plan_tables()["lo"].shape[2]
        draws = _draws(seeds, width, horizon)
        a = self.agents
        self.noise_std, self.pause_chance = draws["noise_std"], draws["pause_chance"]
        self.speed, self.u_spot, self.u_alt, self.u_keep = (
            draws[k][:, a] for k in ("speed", "u_spot", "u_alt", "u_keep")
        )
        # Per-step draws: (N, T, agent[, axis]).
        self.noise, self.u_pause, self.pause_len = (
            draws[k][:, :, a] for k in ("noise", "u_pause", "pause_len")
        )
        self.strategies = np.array(strategies, dtype=np.int64)
        for name, value in self._plans(self.strategies, slice(None)).items():
            setattr(self, name, value)
        self.pause = np.zeros((len(self.strategies), len(a)), np.int64)

    def _plans(self, strategies: np.ndarray, rows: slice | np.ndarray) -> dict[str, np.ndarray]:
        """The plans of ``strategies`` drawn with the draws of ``rows``, each agent at its first waypoint."""
        t = {k: v[strategies][:, self.agents] for k, v in _plan_tables().items()}
        use_alt = (self.u_alt[rows] < t["alt_chance"])[..., None]
        lo = np.where(use_alt, t["alt_lo"], t["lo"])
        hi = np.where(use_alt, t["alt_hi"], t["hi"])
        target = lo + np.floor(self.u_spot[rows] * (hi - lo + 1)).astype(np.int64)
        visited = self.u_keep[rows] < t["keep"]
        # A skipped waypoint sits where the previous one does, so walking never heads for it.
        previous = np.broadcast_to(np.array([STARTS[a].lo for a in self.agents]), target[:, :, 0].shape)
        for w in range(target.shape[2]):
            target[:, :, w] = np.where(visited[:, :, w, None], target[:, :, w], previous)
            previous = target[:, :, w]
        shape = target.shape[:2]
        return {
            "count": t["count"],
            "target": target,
            "tol": np.where(visited, t["tol"], _SKIPPED_TOL),
            "gate": np.where(visited, t["gate"], _OPEN),
            "pocket": t["pocket"],
            "partner_waypoint": t["partner_waypoint"],
            "precise": t["precise"],
            "idx": np.zeros(shape, np.int64),
            "reached": np.full(shape, -1, np.int64),
        }

    def replan(self, rows: np.ndarray, strategies: np.ndarray) -> None:
        """Give ``rows`` the plans of ``strategies`` from their first waypoint, keeping their draws."""
        self.strategies[rows] = strategies
        for name, value in self._plans(self.strategies[rows], rows).items():
            getattr(self, name)[rows] = value

    def restart(self, rows: np.ndarray, other: _Followers) -> None:
        """Replace ``rows`` by the episodes of ``other`` (followers of the same agents)."""
        for name, value in vars(other).items():
            if isinstance(value, np.ndarray):
                getattr(self, name)[rows] = value

    def partner_reached(self, gate: np.ndarray, pocket: np.ndarray, nxt: np.ndarray) -> np.ndarray:
        """Partner gates read from the partner's own plan: it has reached the waypoint of the event.

        Only for followers of both agents; what ``demonstrate`` plays."""
        return self.reached[:, ::-1] >= _at(self.partner_waypoint, nxt)

    def _advance(self, pos: np.ndarray, door_open: np.ndarray, partner_ready: PartnerReady) -> None:
        for _ in range(_ADVANCE_PASSES):
            here = np.abs(_at(self.target, self.idx) - pos).max(axis=-1) <= _at(self.tol, self.idx)
            self.reached = np.where(here, np.maximum(self.reached, self.idx), self.reached)
            nxt = np.minimum(self.idx + 1, self.count - 1)
            gate, pocket = _at(self.gate, nxt), _at(self.pocket, nxt)
            door = np.take_along_axis(door_open, np.where(gate == _DOOR, pocket, 0), axis=1)
            partner = (gate >= _PARTNER_AT_DOOR) & partner_ready(gate, pocket, nxt)
            open_ = (gate == _OPEN) | ((gate == _DOOR) & door) | partner
            move_on = here & (self.idx < self.count - 1) & open_
            if not move_on.any():
                break
            self.idx += move_on

    def act(
        self, steps: int | np.ndarray, pos: np.ndarray, door_open: np.ndarray, partner_ready: PartnerReady
    ) -> np.ndarray:
        """(N, agent, 2) moves in cells at episode step ``steps`` (one for all, or (N,) per episode), from
        the followed agents' positions (N, agent, col/row) in tenths and the doors (N, door)."""
        self._advance(pos, door_open, partner_ready)
        delta = (_at(self.target, self.idx) - pos) / 10.0
        dist = np.sqrt((delta**2).sum(axis=-1))
        move = delta * np.minimum(1.0, self.speed / np.maximum(dist, 1e-9))[..., None]
        move = np.where(np.abs(delta) <= _SNAP, delta, move)
        noisy = ~_at(self.precise, self.idx) & (dist > self.speed)
        at = (slice(None), steps) if isinstance(steps, int) else (np.arange(len(pos)), steps)
        move += np.where(noisy[..., None], self.noise_std[:, None, None] * self.noise[at], 0.0)
        start = (self.pause == 0) & (self.u_pause[at] < self.pause_chance[:, None])
        self.pause = np.where(start, self.pause_len[at], self.pause)
        move *= (self.pause == 0)[..., None]
        self.pause = np.maximum(self.pause - 1, 0)
        return move


def _check_strategies(strategies) -> np.ndarray:
    strategies = np.asarray(strategies).reshape(-1)
    if strategies.size and not np.issubdtype(strategies.dtype, np.integer):
        raise ValueError(f"Strategies must be integer labels 0-{NUM_STRATEGIES - 1}, got {strategies.dtype}.")
    bad = strategies[(strategies < 0) | (strategies >= NUM_STRATEGIES)]
    if bad.size:
        raise ValueError(
            f"Unknown Fetch-Quest strategies {sorted(set(bad.tolist()))}; use labels 0-{NUM_STRATEGIES - 1}."
        )
    return strategies.astype(np.int64)


def _check_seeds(seeds, count: int) -> np.ndarray:
    seeds = np.asarray(seeds).reshape(-1)
    if len(seeds) != count:
        raise ValueError(f"Got {count} strategies but {len(seeds)} seeds; pass one seed per episode.")
    if seeds.size and not np.issubdtype(seeds.dtype, np.integer):
        raise ValueError(f"Seeds must be integers, got {seeds.dtype}.")
    return seeds


def demonstrate(strategies: Sequence[int], seeds: Sequence[int], max_steps: int = MAX_STEPS) -> list[Episode]:
    """Play one scripted episode per (strategy, seed), all in one batched simulator.

    Episode i plays ``strategies[i]`` with the variation drawn from ``np.random.default_rng(seeds[i])``,
    so the same pair always gives the same episode. An episode ends at its success or at ``max_steps``.
    """
    strategies = _check_strategies(strategies)
    seeds = _check_seeds(seeds, len(strategies))
    if max_steps < 1:
        raise ValueError(f"max_steps must be at least 1, got {max_steps}.")
    n = len(strategies)
    if n == 0:
        return []
    followers = _Followers((HUMAN, ROBOT), strategies, seeds, max_steps)
    sim = FetchQuestSim(n, max_steps=max_steps)
    states = sim.reset()
    rec_states = np.zeros((max_steps, n, states.shape[1]), np.float32)
    rec_actions = np.zeros((max_steps, n, 4), np.float32)
    length = np.full(n, max_steps)
    success = np.zeros(n, bool)
    running = np.ones(n, bool)
    for step in range(max_steps):
        moves = followers.act(step, sim.agents.transpose(2, 0, 1), sim.door_open.T, followers.partner_reached)
        actions = moves.reshape(n, 4).astype(np.float32)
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


_WAIT_BOXES = np.array([(s.lo, s.hi) for s in POCKET_WAIT]) + np.array([[-1], [1]]) * POCKET_WAIT[0].tol
"""(pocket, lo/hi, col/row) tenths: where a scripted agent waits for a door, within its tolerance."""


def _partner_state(pos: np.ndarray, held: np.ndarray) -> tuple[np.ndarray, ...]:
    """What the partner gates read from the game state, for agents at ``pos`` (N, agent, col/row) tenths
    holding ``held`` (agent, N) diamonds.

    Returns, per agent about its partner and per pocket (N, agent, pocket): the partner waits at that
    pocket's door (or is already inside, or holds its diamond), and the partner has left it with its
    diamond. Per episode (N,): the strategy is still open (no diamond held, nobody inside a pocket) and
    settled (a diamond held, which is never dropped)."""
    partner = pos[:, ::-1, None, :]
    partner_has = held.T[:, ::-1, None] == np.arange(len(POCKET_CELLS))
    inside = (np.abs(pos[:, :, None, None, :] - POCKET_CELLS) < 10).all(axis=-1).any(axis=-1)
    partner_inside = inside[:, ::-1]
    waiting = ((partner >= _WAIT_BOXES[:, 0]) & (partner <= _WAIT_BOXES[:, 1])).all(axis=-1)
    settled = (held >= 0).any(axis=0)
    still_open = ~settled & ~inside.any(axis=(1, 2))
    return waiting | partner_inside | partner_has, partner_has & ~partner_inside, still_open, settled


class ScriptedAgent:
    """One agent of the scripted demonstrator, reacting to whatever plays the other agent.

    It walks the plans of ``demonstrate`` with the same per-episode draws (strategy ``strategies[i]``,
    variation from ``seeds[i]``), but tests its partner gates on the game state instead of a scripted
    partner's plan: the partner waits at a pocket's door when it stands where a scripted agent waits for
    that door (or is inside the pocket already, or holds its diamond), and has left the pocket once it
    holds the pocket's diamond outside the door and diamond cells. A partner that never comes leaves the
    agent waiting, as a person would. Episodes are vectorised like the simulator's; the noise and pause
    draws cover ``MAX_STEPS`` steps of an episode and repeat after that.
    """

    agent: int

    def __init__(self, strategies: np.ndarray, seeds: np.ndarray):
        strategies = _check_strategies(strategies)
        if len(strategies) == 0:
            raise ValueError(f"{type(self).__name__} needs at least one episode; got no strategies.")
        self.seeds = _check_seeds(seeds, len(strategies)).copy()
        """(N,) noise seed of each episode."""
        self._followers = _Followers((self.agent,), strategies, self.seeds, MAX_STEPS)
        self._switch = np.full(len(strategies), -1, np.int64)
        """Strategy asked for by ``set_strategy`` and not applied yet, -1 for none."""

    @property
    def num_envs(self) -> int:
        return len(self.seeds)

    @property
    def strategies(self) -> np.ndarray:
        """(N,) strategy each episode plays now."""
        return self._followers.strategies.copy()

    def reset(
        self,
        mask: np.ndarray | None = None,
        strategies: np.ndarray | None = None,
        seeds: np.ndarray | None = None,
    ) -> None:
        """Restart the masked episodes (all without a mask) from their start, as the simulator's reset does.

        ``strategies`` / ``seeds``: new values for them, one per episode (N,) or one per masked episode;
        without them an episode replays its strategy and seed."""
        rows = self._rows(mask)
        new = self._per_row(strategies, rows, self._followers.strategies, "strategies")
        new_seeds = self._per_row(seeds, rows, self.seeds, "seeds")
        new, new_seeds = _check_strategies(new), _check_seeds(new_seeds, len(new))
        if len(rows):
            self._followers.restart(rows, _Followers((self.agent,), new, new_seeds, MAX_STEPS))
        self.seeds[rows] = new_seeds
        self._switch[rows] = -1

    def set_strategy(self, mask: np.ndarray, strategies: np.ndarray) -> None:
        """Switch the masked episodes to ``strategies`` ((N,) or one per masked episode) mid-episode.

        The switch happens at the next ``act`` that finds the strategy still open: no diamond held and
        nobody inside a pocket (it waits for an agent inside a pocket to come out, so no one is shut
        in). The agent then walks the new strategy's plan from its first leg, from where it stands.
        Once a diamond is held the strategy is settled (diamonds are never dropped) and the switch is
        dropped; ``strategies`` says what each episode plays."""
        rows = self._rows(mask)
        self._switch[rows] = _check_strategies(self._per_row(strategies, rows, None, "strategies"))

    def act(self, sim: FetchQuestSim) -> np.ndarray:
        """(N, 2) float32 action of this agent for the simulator's current state."""
        if sim.num_envs != self.num_envs:
            raise ValueError(
                f"{type(self).__name__} plays {self.num_envs} episodes but the simulator runs "
                f"{sim.num_envs}; make it with one strategy and seed per simulated episode."
            )
        pos = sim.agents.transpose(2, 0, 1)
        waiting, out, open_, settled = _partner_state(pos, sim.held)
        pending = self._switch >= 0
        if pending.any():
            switch = np.flatnonzero(pending & open_)
            self._followers.replan(switch, self._switch[switch])
            self._switch[switch] = -1
            self._switch[pending & settled] = -1
        me = [self.agent]
        waiting, out = waiting[:, me], out[:, me]

        def partner_ready(gate: np.ndarray, pocket: np.ndarray, nxt: np.ndarray) -> np.ndarray:
            chosen = np.where((gate == _PARTNER_AT_DOOR)[..., None], waiting, out)
            return np.take_along_axis(chosen, pocket[..., None], axis=-1)[..., 0]

        moves = self._followers.act(sim.steps % MAX_STEPS, pos[:, me], sim.door_open.T, partner_ready)
        return moves[:, 0].astype(np.float32)

    def _rows(self, mask: np.ndarray | None) -> np.ndarray:
        if mask is None:
            return np.arange(self.num_envs)
        mask = np.asarray(mask)
        if mask.shape != (self.num_envs,) or mask.dtype != bool:
            raise ValueError(
                f"mask must be a bool array of shape ({self.num_envs},), one entry per episode; got "
                f"{mask.dtype} {mask.shape}."
            )
        return np.flatnonzero(mask)

    def _per_row(self, values, rows: np.ndarray, current: np.ndarray | None, what: str) -> np.ndarray:
        if values is None:
            if current is None:
                raise ValueError(f"Pass the {what} to switch to.")
            return current[rows]
        values = np.asarray(values).reshape(-1)
        if len(values) == self.num_envs:
            return values[rows]
        if len(values) == len(rows):
            return values
        raise ValueError(
            f"Got {len(values)} {what} for {len(rows)} masked of {self.num_envs} episodes; pass one per "
            "episode or one per masked episode."
        )


class ScriptedHuman(ScriptedAgent):
    """The scripted demonstrator's human half, reacting to whatever plays the robot."""

    agent = HUMAN


class ScriptedRobot(ScriptedAgent):
    """The scripted demonstrator's robot half, reacting to whatever plays the human."""

    agent = ROBOT
