"""People at the game: episodes played live at the game's rate, then kept, thrown away or played again.

A session cycles through three phases. *Choose*: the strategy of the next episode is picked (keys 0-3,
or Space when ``--strategy`` fixed it). *Play*: every tick reads the players' input, asks the teammate
for the robot's move and steps the game. *Review*: Enter keeps the episode, Backspace throws it away,
R plays it again with the same strategy. Esc (or closing the window) ends the session; F12 saves a
screenshot. Everything is driven by the pygame events of each tick, so a test feeds synthetic ones.

The human is always agent 0. The robot's move comes from a ``Teammate``: a second person
(``cogail record``), a trained policy or a scripted robot (``cogail play``). ``Session`` plays
2D-Fetch-Quest; what differs in another game (its simulator, picture, panel lines, keys and episodes)
lives in hooks that a subclass overrides (``humans/handover_session.py``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np

from cogail_lerobot.data.episode import Episode
from cogail_lerobot.data.original import demo_role
from cogail_lerobot.envs.fetch_quest.gym_env import FPS
from cogail_lerobot.envs.fetch_quest.layout import MAX_STEPS
from cogail_lerobot.envs.fetch_quest.render import render_surface
from cogail_lerobot.envs.fetch_quest.simulator import FetchQuestSim, StepResult
from cogail_lerobot.evaluation.interactive import held_diamonds
from cogail_lerobot.experts.fetch_quest import TASK
from cogail_lerobot.humans.controls import Controls, game_action
from cogail_lerobot.humans.window import AGENT_COLORS, GameWindow, pygame

if TYPE_CHECKING:
    from cogail_lerobot.envs.simulators import Simulator

STRATEGY_KEYS = {pygame.K_0: 0, pygame.K_1: 1, pygame.K_2: 2, pygame.K_3: 3}
NUM_STRATEGIES = len(STRATEGY_KEYS)
_TEXT = (235, 235, 235)
_HINT = (170, 170, 170)


def describe_strategy(strategy: int) -> str:
    """Strategy s: the human fetches D(s // 2), the robot the other; s % 2 says who first (0 the human)."""
    first = "human" if strategy % 2 == 0 else "robot"
    return f"human fetches D{strategy // 2}, robot D{1 - strategy // 2}, {first} first"


class Teammate(Protocol):
    """Plays the robot beside the human."""

    title: str
    """Who plays the robot, for the panel and the saved provenance."""

    def reset(self, strategy: int, sim: Simulator) -> None:
        """A new episode of ``strategy`` (what the human means to play) starts in ``sim`` (one episode)."""

    def act(self, state: np.ndarray, human: np.ndarray, moves: np.ndarray) -> np.ndarray:
        """The robot's move (2-D in Fetch-Quest) from ``state``, with the human's move of this step
        ``human`` known, and ``moves`` (players, ...) everything the players pressed."""

    def status(self) -> str:
        """One panel line: what the robot makes of the game now ("" for nothing)."""

    def trace(self) -> dict[str, np.ndarray]:
        """Per-step values of the last ``act`` to keep with the episode (e.g. the code z)."""


class SecondPlayer:
    """The robot played by a second person: the second set of keys or stick."""

    title = "a second person"

    def reset(self, strategy: int, sim: Simulator) -> None:
        pass

    def act(self, state: np.ndarray, human: np.ndarray, moves: np.ndarray) -> np.ndarray:
        return moves[1]

    def status(self) -> str:
        return ""

    def trace(self) -> dict[str, np.ndarray]:
        return {}


@dataclass
class PlayedEpisode:
    """One 2D-Fetch-Quest episode as it was played: T steps."""

    states: np.ndarray
    """(T + 1, S) states before each step, then the one the last step reached."""
    actions: np.ndarray
    """(T, A) joint actions applied, the human's first."""
    strategy: int
    success: bool
    trace: dict[str, np.ndarray] = field(default_factory=dict)
    """Per-step teammate values, each (T, ...)."""

    @property
    def role(self) -> int | None:
        """Who held a diamond first (0 the human, 1 the robot; a tie counts for the human), read off the
        states as the converter of the original demonstrations does; None if nobody ever held one."""
        raw = self.states.astype(np.float64)
        raw[:, :8] *= 10.0  # state positions are cells / 10
        return demo_role(raw)

    @property
    def true_role(self) -> int:
        """The role the human meant to play, beside a role switch's detected one: the strategy's."""
        return self.strategy % 2

    @property
    def scene_role(self) -> int | None:
        """The role the scene was set up for (None: Fetch-Quest's one level serves both)."""
        return None

    @property
    def ended_by(self) -> str:
        return "success" if self.success else "step cap"

    @property
    def outcome(self) -> str:
        """The review's banner."""
        return "Won" if self.success else f"Time ran out after {len(self.actions)} steps"

    @property
    def task(self) -> str:
        return TASK

    def to_episode(self, source_id: int) -> Episode:
        role = self.role
        if role is None:
            raise ValueError("Neither agent ever held a diamond, so the episode has no role to label it by.")
        return Episode(
            states=self.states[:-1].astype(np.float32),
            actions=self.actions.astype(np.float32),
            success=self.success,
            strategy=self.strategy,
            role=role,
            task=self.task,
            source_id=source_id,
        )


@dataclass
class SessionConfig:
    episodes: int | None = None
    """Episodes to keep before the session ends by itself; None: until Esc."""
    strategy: int | None = None
    """Play every episode with this strategy (Space starts one); None: choose with keys 0-3."""
    max_steps: int = MAX_STEPS
    fps: float | None = FPS
    """Ticks per second (the game's rate); None runs as fast as it can (tests)."""
    keep_failures: bool = False
    """Whether an episode that ran out of time may be kept (demonstrations must win; play sessions not)."""
    need_role: bool = True
    """Whether a kept episode needs a role label (someone held a diamond): it does to become a dataset
    episode."""
    screenshot_dir: Path = Path(".")


class Session:
    """The choose / play / review loop; ``kept`` holds the kept episodes, also after an interruption."""

    game_fps: float = FPS
    """The game's own rate, by which the panel counts time."""
    num_strategies: int = NUM_STRATEGIES
    start_key: int = pygame.K_SPACE
    """Starts an episode when ``--strategy`` fixed it."""
    restart_key: int = pygame.K_r
    """Restarts the episode being played or reviewed."""

    def __init__(
        self,
        window: GameWindow,
        controls: Controls,
        teammate: Teammate,
        config: SessionConfig,
        events: Callable[[], list[pygame.event.Event]] | None = None,
    ):
        if config.strategy is not None and config.strategy not in range(self.num_strategies):
            raise ValueError(f"strategy {config.strategy} must be one of 0..{self.num_strategies - 1}.")
        if config.episodes is not None and config.episodes < 1:
            raise ValueError(f"episodes {config.episodes} must be at least 1.")
        self.window, self.controls, self.teammate, self.config = window, controls, teammate, config
        self.events = events or pygame.event.get
        self.kept: list[PlayedEpisode] = []
        self.screenshots: list[Path] = []
        self.sim = self._make_sim()
        self._first_state = self.sim.reset()[0].copy()
        self._phase = "choose"
        self._strategy = config.strategy
        self._notice = ""
        self._last: PlayedEpisode | None = None

    @property
    def phase(self) -> str:
        """The phase: "choose", "play" or "review"."""
        return self._phase

    @property
    def state(self) -> np.ndarray:
        """The (10,) state on the board now."""
        return self._first_state if self._phase == "choose" else self._states[-1]

    def run(self) -> list[PlayedEpisode]:
        """Play until Esc, a closed window or ``config.episodes`` kept; returns the kept episodes."""
        clock = pygame.time.Clock()
        while True:
            events = self.events()
            self.controls.handle(events)
            pressed = [e.key for e in events if e.type == pygame.KEYDOWN]
            if pygame.K_F12 in pressed:
                self._screenshot()
            if pygame.K_ESCAPE in pressed or any(e.type == pygame.QUIT for e in events):
                return self.kept
            if self._phase == "choose":
                self._choose(pressed)
            elif self._phase == "play":
                self._play(pressed)
            else:
                self._review(pressed)
            if self.config.episodes is not None and len(self.kept) >= self.config.episodes:
                return self.kept
            self._draw()
            if self.config.fps:
                clock.tick(self.config.fps)

    def _choose(self, pressed: list[int]) -> None:
        if self.config.strategy is None:
            chosen = [STRATEGY_KEYS[k] for k in pressed if k in STRATEGY_KEYS]
            if chosen:
                self._start(chosen[-1])
        elif self.start_key in pressed:
            self._start(self.config.strategy)

    def _start(self, strategy: int) -> None:
        self._states = [self._reset_scene()]
        self._actions: list[np.ndarray] = []
        self._traces: list[dict[str, np.ndarray]] = []
        self.teammate.reset(strategy, self.sim)
        self._strategy, self._notice = strategy, ""
        self._phase = "play"  # last: whatever reads the session sees a complete episode start

    def _play(self, pressed: list[int]) -> None:
        if pygame.K_BACKSPACE in pressed:
            self._phase, self._notice = "choose", "episode thrown away"
            return
        if self.restart_key in pressed:
            self._start(self._strategy)
            return
        moves = self.controls.actions()
        state = self._states[-1]
        robot = self._robot_move(self.teammate.act(state, moves[0], moves))
        joint = np.concatenate([moves[0], robot]).astype(np.float32)
        result = self.sim.step(joint[None])
        self._actions.append(joint)
        self._traces.append(self.teammate.trace())
        self._states.append(result.final_states[0])
        if result.done[0]:
            trace = {key: np.stack([t[key] for t in self._traces]) for key in self._traces[0]}
            states, actions = np.stack(self._states), np.stack(self._actions)
            self._last = self._played(states, actions, result, trace)
            self._phase = "review"

    def _review(self, pressed: list[int]) -> None:
        episode = self._last
        if pygame.K_RETURN in pressed:
            refusal = self._refusal(episode)
            if refusal:
                self._notice = refusal
                return
            self.kept.append(episode)
            self._phase = "choose"
            self._notice = f"kept episode {len(self.kept)} ({len(episode.actions)} steps)"
        elif pygame.K_BACKSPACE in pressed:
            self._phase, self._notice = "choose", "episode thrown away"
        elif self.restart_key in pressed:
            self._start(episode.strategy)

    def _refusal(self, episode: PlayedEpisode) -> str:
        if not episode.success and not self.config.keep_failures:
            return "only won episodes are kept as demonstrations: R to redo, Backspace to throw away"
        if self.config.need_role and episode.role is None:
            return "nobody held a diamond, so the episode has no role: R to redo, Backspace to throw away"
        return ""

    def _screenshot(self) -> None:
        name = time.strftime("cogail_%Y%m%d_%H%M%S") + f"_{len(self.screenshots)}.png"
        self.screenshots.append(self.window.screenshot(Path(self.config.screenshot_dir) / name))
        self._notice = f"screenshot saved to {self.screenshots[-1]}"

    def _draw(self) -> None:
        choosing, state = self._phase == "choose", self.state
        target = "" if self.config.episodes is None else f" of {self.config.episodes}"
        header = f"kept {len(self.kept)}{target}"
        if not choosing:
            header += f" · strategy {self._strategy}: {self._describe(self._strategy)}"
        lines = [(header, _TEXT)]
        steps = 0 if choosing else len(self._actions)
        fps = self.game_fps
        lines.append(
            (f"time {steps / fps:4.1f} s of {self.config.max_steps / fps:.0f} s   (step {steps})", _TEXT)
        )
        status = self.teammate.status() if self._phase == "play" else ""
        lines += self._status_lines(state, status)
        lines.append((self._notice or self._hint(), _HINT))
        self.window.show(self._board(state), lines, self._banner())

    def _hint(self) -> str:
        start, restart = (pygame.key.name(k).capitalize() for k in (self.start_key, self.restart_key))
        if self._phase == "choose":
            begin = f"0-{self.num_strategies - 1}: choose a strategy and start"
            if self.config.strategy is not None:
                begin = f"{start}: start"
            return f"{begin}   Esc: quit   F12: screenshot"
        if self._phase == "play":
            return f"{restart}: restart   Backspace: throw away   Esc: quit"
        return f"Enter: keep   Backspace: throw away   {restart}: redo   Esc: quit"

    def _banner(self) -> tuple[str, str] | None:
        if self._phase == "choose":
            if self.config.strategy is None:
                return f"Press 0-{self.num_strategies - 1} to choose the strategy", "info"
            return (
                f"Strategy {self.config.strategy}: press {pygame.key.name(self.start_key).capitalize()}",
                "info",
            )
        if self._phase == "review":
            return self._last.outcome, "won" if self._last.success else "lost"
        return None

    # What differs between games: the hooks a game's session overrides.

    def _make_sim(self) -> Simulator:
        """The one-episode simulator of the game."""
        return FetchQuestSim(1, max_steps=self.config.max_steps)

    def _reset_scene(self) -> np.ndarray:
        """Start a new scene; its first (S,) state."""
        return self.sim.reset()[0]

    def _robot_move(self, move: np.ndarray) -> np.ndarray:
        """The teammate's move as the game applies it."""
        return game_action(move)

    def _played(
        self, states: np.ndarray, actions: np.ndarray, result: StepResult, trace: dict[str, np.ndarray]
    ) -> PlayedEpisode:
        """The episode that ``result``'s step ended."""
        return PlayedEpisode(states, actions, self._strategy, bool(result.success[0]), trace)

    def _describe(self, strategy: int) -> str:
        return describe_strategy(strategy)

    def _status_lines(self, state: np.ndarray, robot_status: str) -> list[tuple[str, tuple[int, int, int]]]:
        """The panel's lines about the agents: what the board does not say."""
        held = held_diamonds(state[None])[0]
        # The state holds door1's flag before door0's.
        doors = "   ".join(f"door{i} {'open' if state[9 - i] > 0.5 else 'shut'}" for i in (0, 1))
        holding = [f"D{int(h)}" if h >= 0 else "nothing" for h in held]
        return [
            (f"{doors}   human holds {holding[0]}", AGENT_COLORS[0]),
            (f"robot ({self.teammate.title}) holds {holding[1]}   {robot_status}", AGENT_COLORS[1]),
        ]

    def _board(self, state: np.ndarray) -> pygame.Surface:
        """The game's picture of ``state``."""
        return render_surface(state)

    def close(self) -> None:
        """Let go of what the game holds (simulator processes, input listeners)."""
