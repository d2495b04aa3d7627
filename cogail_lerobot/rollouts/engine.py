"""One loop for every protocol that plays whole episodes: a robot seat, a human seat, and recorders.

N episodes start together in one batched simulator and each is counted until it ends (success, failure,
the step cap, or its own length, e.g. the end of a replayed demo). Whatever plays the human moves first:
its move of the step is known before the robot acts, as in the original's evaluation. Without a human
seat the robot seat plays both halves (self-play). Finished episodes are restarted by the simulator and
play on unrecorded until every episode has ended, so the batch keeps its shape.

What a protocol keeps (outcomes, failure reasons, codes, rerun frames, role traces) comes from
recorders, which see every step; the loop itself is the same for all of them.

``run_steps`` is the streaming form the trainer's rollouts use: self-play of episodes that outlive the
call (an update's worth of steps at a time), each step handed to a recorder as the stream reports it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from cogail_lerobot.envs.fetch_quest.simulator import StepResult
from cogail_lerobot.envs.history import StateHistory
from cogail_lerobot.rollouts.seats import HumanSeat, RobotSeat

if TYPE_CHECKING:
    from cogail_lerobot.envs.simulators import Simulator


@dataclass
class Step:
    """One step of the batch, as recorders see it."""

    t: int
    history: np.ndarray
    """(N, K*S) history the step was chosen from, newest frame last (a live buffer: copy to keep)."""
    human: np.ndarray | None
    """(N, A_H) the human seat's moves; None in self-play."""
    joint: np.ndarray
    """(N, A) joint actions applied."""
    result: StepResult
    active: np.ndarray
    """(N,) episodes still counted when the step was taken."""
    ended: np.ndarray
    """(N,) episodes that end with this step."""
    robot: RobotSeat


class Recorder(Protocol):
    def record(self, step: Step) -> None:
        """Keep what this protocol needs of ``step``."""


@dataclass
class Outcome:
    success: np.ndarray
    """(N,) bool: the episode was won."""
    lengths: np.ndarray
    """(N,) steps played."""
    ended_by: np.ndarray
    """(N,) str: "success", "step cap", "failure" or "length" (its own end came first)."""


def run_episodes(
    sim: Simulator,
    first_states: np.ndarray,
    robot: RobotSeat,
    human: HumanSeat | None,
    history: int,
    lengths: np.ndarray | None = None,
    recorders: Sequence[Recorder] = (),
    before_step: Callable[[int, Simulator, np.ndarray], None] | None = None,
) -> Outcome:
    """Play the sim's N episodes from ``first_states`` (N, S) until all have ended.

    Args:
        history: Frames of state history the seats read (K).
        lengths: (N,) steps each episode may last at most (e.g. a replayed demo's length; 0: not played);
            None: the simulator's step cap.
        before_step: Called as ``before_step(t, sim, active)`` before the human moves at step t (where a
            strategy switch is asked of a scripted partner).
    """
    n = sim.num_envs
    lengths = np.full(n, sim.max_steps, np.int64) if lengths is None else np.asarray(lengths, np.int64)
    states = StateHistory(n, history, first_states.shape[1])
    states.reset(first_states)
    robot.start(first_states)
    active = lengths > 0
    success, played, no_failure = np.zeros(n, bool), np.zeros(n, np.int64), np.zeros(n, bool)
    ended_by = np.full(n, "", dtype=object)
    for t in range(int(min(lengths.max(initial=0), sim.max_steps))):
        if before_step is not None:
            before_step(t, sim, active)
        obs = states.buffer
        if human is None:
            moves = None
            joint = robot.act(sim, obs, None)
        else:
            moves = np.asarray(human.act(sim, obs), dtype=np.float32)
            joint = np.concatenate([moves, robot.act(sim, obs, moves)], axis=1)
        result = sim.step(joint)
        ended = active & (result.done | (t + 1 >= lengths))
        if recorders:
            step = Step(t, obs, moves, joint, result, active.copy(), ended, robot)
            for recorder in recorders:
                recorder.record(step)
        played += active
        success |= result.success & active
        if ended.any():
            failure = getattr(result, "failure", no_failure)
            ended_by[ended] = np.select(
                [result.success[ended], result.truncated[ended], failure[ended]],
                ["success", "step cap", "failure"],
                "length",
            )
            active &= ~ended
        if not active.any():
            break
        states.push(result.states, new_episode=result.done)
        robot.observe(result)
    return Outcome(success, played, ended_by.astype(str))


class Stream[StreamResult](Protocol):
    """N episodes that run on across calls (``gail.rollout.EpisodeStreams``): each keeps its history and
    restarts itself, with whatever a new episode draws, inside ``step``."""

    sim: Simulator

    @property
    def obs(self) -> np.ndarray:
        """(N, K*S) current histories, newest frame last."""

    def step(self, actions: np.ndarray) -> StreamResult:
        """Apply (N, A) joint actions; what the step reports."""


def run_steps[StreamResult](
    streams: Stream[StreamResult],
    robot: RobotSeat,
    steps: int,
    record: Callable[[int, StreamResult], None],
) -> None:
    """``steps`` self-play steps of the streams' episodes, handing ``record(t, result)`` every step's
    report; the episodes go on from where they stand at the next call."""
    for t in range(steps):
        record(t, streams.step(robot.act(streams.sim, streams.obs, None)))
