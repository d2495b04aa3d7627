"""Strategy switch: the partner is asked to switch at the given step or event, once, and the step it
actually switches at is what the results count from."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cogail_lerobot.evaluation import protocols
from cogail_lerobot.evaluation.interactive import play
from cogail_lerobot.evaluation.strategy_switch import Switcher, code_curve, nearest_centroid


class RecordingPartner:
    """Stands still; records every ``set_strategy`` call and the strategies it played at each step.

    ``delay``: steps before an asked switch takes effect; None drops every switch (as the scripted human
    does once a diamond is held)."""

    def __init__(self, strategies: np.ndarray, delay: int | None = 0, first_move=(0.0, 0.0)):
        self.strategies = np.array(strategies)
        self.delay, self.first_move = delay, np.array(first_move, np.float32)
        self.calls: list[tuple[int, np.ndarray, np.ndarray]] = []
        self.played: list[np.ndarray] = []
        self._pending: list[tuple[int, np.ndarray, np.ndarray]] = []

    def set_strategy(self, mask, strategies):
        self.calls.append((len(self.played), mask.copy(), np.array(strategies)))
        if self.delay is not None:
            self._pending.append((len(self.played) + self.delay, mask.copy(), np.array(strategies)))

    def act(self, sim, obs):
        for due, mask, strategies in self._pending:
            if due == len(self.played):
                self.strategies = np.where(mask, strategies, self.strategies)
        self.played.append(self.strategies.copy())
        moves = np.zeros((sim.num_envs, 2), np.float32)
        moves[sim.steps == 0] = self.first_move
        return moves


def _idle_robot(planned_robot, n: int):
    return planned_robot(np.zeros((1, n, 2), np.float32))


@pytest.mark.parametrize(("delay", "switched_at"), [(0, 5), (3, 8), (None, -1)])
def test_partner_is_asked_once_at_the_step_and_the_switch_counts_from_when_it_happened(
    planned_robot, delay, switched_at
):
    old, new = np.array([0, 1, 2]), np.array([2, 3, 0])
    partner = RecordingPartner(old, delay=delay)
    switcher = Switcher(partner, new, step=5)
    result = play(_idle_robot(planned_robot, 3), partner, 3, max_steps=20, before_step=switcher)
    switcher.finish(result.lengths)
    assert [t for t, _, _ in partner.calls] == [5]
    _, mask, targets = partner.calls[0]
    assert mask.all() and targets.tolist() == new.tolist()
    assert switcher.asked_step.tolist() == [5, 5, 5]
    assert switcher.switch_step.tolist() == [switched_at] * 3
    if switched_at >= 0:
        assert all((s == old).all() for s in partner.played[:switched_at])
        assert all((s == new).all() for s in partner.played[switched_at:])


def test_first_door_event_asks_when_someone_first_stands_on_a_button(planned_robot):
    # Episode 0's human steps from (3, 2) onto the button at (4, 1) with its first move; episode 1 idles.
    partner = RecordingPartner(np.array([0, 0]), first_move=(0.9, -0.9))
    partner_moves = partner.act

    def act(sim, obs):
        moves = partner_moves(sim, obs)
        moves[1] = 0.0
        return moves

    partner.act = act
    switcher = Switcher(partner, np.array([2, 2]), event="first_door")
    result = play(_idle_robot(planned_robot, 2), partner, 2, max_steps=10, before_step=switcher)
    switcher.finish(result.lengths)
    assert switcher.asked_step.tolist() == [1, -1]
    assert switcher.switch_step.tolist() == [1, -1]
    with pytest.raises(ValueError, match="either at a step or at an event"):
        Switcher(partner, np.array([2, 2]), step=3, event="first_door")


def test_codes_are_assigned_to_the_nearest_centroid_and_curves_count_around_the_switch():
    centroids = {0: np.array([-1.0, 0.0]), 2: np.array([1.0, 0.0])}
    codes = np.full((6, 2, 2), np.nan)
    codes[:, 0] = [[-0.9, 0], [-0.8, 0], [0.7, 0], [0.9, 0], [1.0, 0], [0.8, 0]]  # switches code at step 2
    codes[:3, 1] = [[-1, 0], [-1, 0], [-1, 0]]  # ends after 3 steps, never follows
    labels = nearest_centroid(codes, centroids)
    assert labels[:, 0].tolist() == [0, 0, 2, 2, 2, 2] and labels[:, 1].tolist() == [0, 0, 0, -1, -1, -1]
    curve = code_curve(labels, np.array([2, 2]), np.array([0, 0]), np.array([2, 2]), np.ones(2, bool), 2)
    assert curve["offset"] == [-2, -1, 0, 1, 2]
    assert curve["new"] == [0.0, 0.0, 0.5, 1.0, 1.0] and curve["old"] == [1.0, 1.0, 0.5, 0.0, 0.0]
    assert curve["episodes"] == [2, 2, 2, 1, 1]


def test_strategy_switch_command_with_the_scripted_human_writes_pairs_and_plots(
    scripted_root, make_checkpoint, tmp_path
):
    out = tmp_path / "eval"
    argv = ["strategy-switch", f"--policy.path={make_checkpoint()}", f"--dataset.root={scripted_root}"]
    argv += ["--pairs", "0:2", "1:3", "--episodes", "2", "--switch.step", "3", "--output_dir", str(out)]
    assert protocols.main(argv) == 0
    results = json.loads((out / "results.json").read_text())
    assert results["protocol"] == "strategy-switch" and results["switch"] == {"step": 3, "event": None}
    assert results["pairs"] == [[0, 2], [1, 3]] and results["episodes_per_pair"] == 2
    (policy,) = results["policies"]
    for key in ("0:2", "1:3"):
        pair = policy["pairs"][key]
        assert pair["episodes"] == 2 and pair["asked"] == 2  # nobody wins within 3 steps
        assert pair["switched"] + pair["switch_dropped"] == pair["asked"]
        assert pair["after_switch"]["episodes"] == pair["switched"]
    # 0 -> 2 changes the robot's diamond and keeps the role; 1 -> 3 likewise.
    assert policy["pairs"]["0:2"]["order_follows_new"] is None
    assert policy["overall"]["episodes"] == 4 and len(policy["code_curve"]["offset"]) == 2 * 40 + 1
    assert set(results["over_training_seeds"]) >= {"after_switch_success", "control_success"}
    report = (out / "report.md").read_text()
    for name in ("switch_outcomes.png", "switch_codes.png"):
        assert f"]({name})" in report and (out / name).read_bytes()[:4] == b"\x89PNG"


def test_a_pair_of_one_strategy_is_refused_with_the_form_it_takes(make_checkpoint, scripted_root, capsys):
    argv = ["strategy-switch", f"--policy.path={make_checkpoint()}", f"--dataset.root={scripted_root}"]
    assert protocols.main([*argv, "--pairs", "1:1"]) == 2
    assert "two different strategies" in capsys.readouterr().err
