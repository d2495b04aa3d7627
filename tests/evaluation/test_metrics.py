"""Metrics on constructed data: intervals that shrink with data, separability of clean and mixed codes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from cogail_lerobot.evaluation.metrics import (
    seed_summary,
    separability,
    success_summary,
    summaries_by,
    t_interval,
    wilson_interval,
)


def _width(interval) -> float:
    return interval[-1] - interval[-2]


def test_wilson_interval_stays_inside_0_1_and_shrinks_with_more_episodes():
    widths = [_width(wilson_interval(n // 2, n)) for n in (10, 100, 1000)]
    assert widths[0] > widths[1] > widths[2] > 0
    low, high = wilson_interval(20, 20)
    assert high == 1.0 and 0.8 < low < 0.9  # an all-success run is not "1.0 +- 0"
    low, high = wilson_interval(0, 20)
    assert low == 0.0 and 0.1 < high < 0.2
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    for n in range(1, 60):  # the interval always holds the rate, even where rounding would nudge it off
        for wins in (0, n):
            low, high = wilson_interval(wins, n)
            assert low <= wins / n <= high
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(3, 2)


def test_t_interval_matches_students_t_and_shrinks_with_more_seeds():
    values = [0.2, 0.4, 0.5, 0.7, 0.6]
    mean, low, high = t_interval(values)
    expected = stats.t.interval(0.95, len(values) - 1, loc=np.mean(values), scale=stats.sem(values))
    np.testing.assert_allclose([low, high], expected)
    assert mean == pytest.approx(0.48)
    rng = np.random.default_rng(0)
    widths = [_width(t_interval(0.5 + 0.1 * rng.standard_normal(n))) for n in (3, 30, 300)]
    assert widths[0] > widths[1] > widths[2]
    one = t_interval([0.7])
    assert one[0] == 0.7 and math.isnan(one[1]) and math.isnan(one[2])


def test_seed_summary_clips_the_interval_to_what_a_rate_can_be():
    summary = seed_summary([0.1, 0.9])
    assert summary["ci95"] == [0.0, 1.0] and summary["mean"] == pytest.approx(0.5)
    assert summary["seeds"] == 2 and summary["values"] == [0.1, 0.9]
    gap = seed_summary([-0.5, 0.5], bounds=(-1.0, 1.0))
    assert gap["ci95"] == [-1.0, 1.0]


def test_success_summary_counts_failures_by_cause_and_lengths_of_wins():
    success = np.array([True, False, False, True, False])
    lengths = np.array([10, 300, 300, 30, 120])
    failures = np.array(["", "timeout", "timeout", "", "drop"])
    summary = success_summary(success, lengths, failures)
    assert summary["episodes"] == 5 and summary["successes"] == 2 and summary["success_rate"] == 0.4
    assert summary["failures"] == {"timeout": 2, "drop": 1}
    assert summary["mean_length"] == 152 and summary["mean_length_success"] == 20
    assert summary["ci95"] == list(wilson_interval(2, 5))
    groups = summaries_by(np.array([0, 0, 1, 1, 1]), success, lengths, failures)
    assert groups["0"]["successes"] == 1 and groups["1"]["episodes"] == 3


def _blobs(spread: float, per_episode: int = 20, episodes: int = 5, seed: int = 0):
    """Codes of 4 strategies x ``episodes`` episodes around 4 far-apart centres; labels and episode ids."""
    rng = np.random.default_rng(seed)
    centres = np.array([[-0.8, -0.8], [-0.8, 0.8], [0.8, -0.8], [0.8, 0.8]])
    labels = np.repeat(np.arange(4), episodes * per_episode)
    groups = np.repeat(np.arange(4 * episodes), per_episode)
    return centres[labels] + spread * rng.standard_normal((len(labels), 2)), labels, groups


def test_perfectly_separated_strategies_score_high_silhouette_and_nmi_one():
    codes, labels, groups = _blobs(spread=0.02)
    result = separability(codes, labels, groups)
    assert result["silhouette"] > 0.95
    assert result["nmi"] == pytest.approx(1.0)
    assert result["knn_accuracy"] == 1.0
    assert result["frames"] == len(codes) and result["labels"] == 4


def test_random_labels_score_near_zero_separability():
    codes, labels, groups = _blobs(spread=0.02)
    shuffled = np.random.default_rng(1).permutation(labels)
    result = separability(codes, shuffled)
    assert abs(result["silhouette"]) < 0.1
    assert result["nmi"] < 0.05
    assert result["knn_accuracy"] < 0.4  # chance is 0.25 for 4 labels


def test_knn_accuracy_is_tested_on_held_out_episodes_not_their_neighbouring_frames():
    # Each episode sits at its own spot, labels drawn per episode: frames of one episode are each
    # other's nearest neighbours, so frame-level folds would score ~1 where episodes tell nothing.
    rng = np.random.default_rng(0)
    per_episode, episodes = 10, 40
    groups = np.repeat(np.arange(episodes), per_episode)
    labels = rng.permutation(np.arange(episodes) % 4)[groups]
    codes = rng.uniform(-1, 1, (episodes, 2))[groups] + 0.001 * rng.standard_normal((len(groups), 2))
    assert separability(codes, labels)["knn_accuracy"] > 0.9
    assert separability(codes, labels, groups)["knn_accuracy"] < 0.5


def test_separability_needs_two_labels_and_a_fold_per_label():
    codes, labels, groups = _blobs(spread=0.1, episodes=1)
    with pytest.raises(ValueError, match="at least 2 strategy labels"):
        separability(codes[labels == 0], labels[labels == 0])
    single_episode = separability(codes, labels, groups)  # one episode per label: nothing to hold out
    assert math.isnan(single_episode["knn_accuracy"]) and single_episode["nmi"] > 0.9
