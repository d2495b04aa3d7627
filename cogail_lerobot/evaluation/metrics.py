"""Numbers every protocol reports: success rates with confidence intervals, failures, separability of ψ.

Two intervals answer two questions. Over the episodes of one trained policy, a success count is a
binomial sample: the Wilson score interval is used because it stays inside [0, 1] and keeps its
coverage at rates near 0 or 1, where the normal approximation collapses (a 20/20 run is not "1.0 ± 0").
Over training seeds, each seed gives one success rate and the seeds are few (5 in the paper), so the
interval of their mean is Student's t. An interval that needs more data than there is (no episodes,
one seed) is NaN, which the JSON writers turn into ``null``.

Separability scores how well ψ's codes of held-out demonstration frames group by strategy label, three
ways that fail differently: the silhouette (geometry of the clusters, -1..1), the cross-validated
accuracy of a k-nearest-neighbour classifier (can the label be read off the code locally), and the
normalised mutual information between k-means clusters and the labels (do the codes form one cluster
per strategy without being told the labels).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import stats

CONFIDENCE = 0.95


def wilson_interval(successes: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson score interval of a success rate from ``successes`` out of ``n`` episodes."""
    if not 0 <= successes <= n:
        raise ValueError(f"Need 0 <= successes <= n, got {successes} successes out of {n}.")
    if n == 0:
        return math.nan, math.nan
    z = stats.norm.ppf(0.5 + confidence / 2)
    rate = successes / n
    centre = (rate + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(rate * (1 - rate) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    # The interval holds the rate; clamping keeps rounding from putting 0/n or n/n a hair outside it.
    return min(rate, max(0.0, centre - half)), max(rate, min(1.0, centre + half))


def t_interval(values: Sequence[float], confidence: float = CONFIDENCE) -> tuple[float, float, float]:
    """(mean, low, high): Student's t interval of the mean of ``values`` (e.g. one rate per seed)."""
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        return math.nan, math.nan, math.nan
    mean = float(values.mean())
    if values.size < 2:
        return mean, math.nan, math.nan
    half = stats.t.ppf(0.5 + confidence / 2, values.size - 1) * values.std(ddof=1) / math.sqrt(values.size)
    return mean, float(mean - half), float(mean + half)


def success_summary(success: np.ndarray, lengths: np.ndarray, failures: np.ndarray | None = None) -> dict:
    """Success rate with its Wilson interval, episode lengths and the failures by cause.

    Args:
        success: (E,) bool per episode.
        lengths: (E,) steps played per episode.
        failures: (E,) str cause of each failed episode (e.g. "timeout", "drop"); ignored where success.
    """
    success = np.asarray(success, dtype=bool)
    lengths = np.asarray(lengths)
    n, wins = int(success.size), int(success.sum())
    low, high = wilson_interval(wins, n)
    causes: dict[str, int] = {}
    if failures is not None:
        names, counts = np.unique(np.asarray(failures)[~success], return_counts=True)
        causes = {str(name): int(count) for name, count in zip(names, counts, strict=True)}
    return {
        "episodes": n,
        "successes": wins,
        "success_rate": wins / n if n else math.nan,
        "ci95": [low, high],
        "mean_length": float(lengths.mean()) if n else math.nan,
        "mean_length_success": float(lengths[success].mean()) if wins else math.nan,
        "failures": causes,
    }


def seed_summary(values: Sequence[float], bounds: tuple[float, float] = (0.0, 1.0)) -> dict:
    """Mean of per-seed values with the t interval over seeds, and the values themselves.

    The interval is clipped to ``bounds``, the range the values can take (rates: [0, 1]): with few
    seeds t's interval is wide and would otherwise claim rates no run can have.
    """
    mean, low, high = t_interval(values)
    low, high = (float(np.clip(v, *bounds)) if math.isfinite(v) else v for v in (low, high))
    return {"mean": mean, "ci95": [low, high], "seeds": len(values), "values": [float(v) for v in values]}


def separability(
    codes: np.ndarray,
    labels: np.ndarray,
    groups: np.ndarray | None = None,
    n_neighbors: int = 5,
    folds: int = 5,
    seed: int = 0,
) -> dict[str, float]:
    """Silhouette, cross-validated k-NN accuracy and k-means NMI of ``codes`` (M, d) against ``labels`` (M,).

    ``groups`` (M,), e.g. each frame's episode, keeps a group's frames within one fold: consecutive frames
    of an episode have nearly the same code, so frame-level folds would test the classifier on the
    episodes it was fitted on. Folds are stratified and capped by the rarest label's count (of groups
    when given); with fewer than two, k-NN accuracy is NaN. k-means gets one cluster per label.
    """
    from sklearn.cluster import KMeans
    from sklearn.metrics import normalized_mutual_info_score, silhouette_score
    from sklearn.model_selection import StratifiedGroupKFold, StratifiedKFold, cross_val_score
    from sklearn.neighbors import KNeighborsClassifier

    codes = np.asarray(codes, dtype=np.float64)
    labels = np.asarray(labels).reshape(-1)
    if codes.ndim != 2 or len(codes) != len(labels):
        raise ValueError(f"Need codes (M, d) and labels (M,), got {codes.shape} and {labels.shape}.")
    classes = np.unique(labels)
    if len(classes) < 2 or len(codes) <= len(classes):
        raise ValueError(
            f"Separability needs at least 2 strategy labels and more frames than labels; got "
            f"{len(classes)} label(s) over {len(codes)} frames. Score a split with several strategies."
        )
    result = {
        "frames": len(codes),
        "labels": len(classes),
        "silhouette": float(silhouette_score(codes, labels)),
    }
    if groups is None:
        per_label = np.unique(labels, return_counts=True)[1]
        split = StratifiedKFold
    else:
        groups = np.asarray(groups).reshape(-1)
        pairs = np.unique(np.stack([labels, groups]), axis=1)
        per_label = np.unique(pairs[0], return_counts=True)[1]
        split = StratifiedGroupKFold
    n_folds = min(folds, int(per_label.min()))
    result["knn_accuracy"] = math.nan
    if n_folds >= 2:
        cv = split(n_splits=n_folds, shuffle=True, random_state=seed)
        train_size = len(codes) - len(codes) // n_folds
        knn = KNeighborsClassifier(n_neighbors=max(1, min(n_neighbors, train_size // 2)))
        scores = cross_val_score(knn, codes, labels, groups=groups, cv=cv)
        result["knn_accuracy"] = float(scores.mean())
    clusters = KMeans(n_clusters=len(classes), n_init=10, random_state=seed).fit_predict(codes)
    result["nmi"] = float(normalized_mutual_info_score(labels, clusters))
    return result


def summaries_by(
    groups: np.ndarray, success: np.ndarray, lengths: np.ndarray, failures: np.ndarray | None = None
) -> dict[str, dict]:
    """``success_summary`` of the episodes of each value of ``groups`` (E,), keyed by that value."""
    groups = np.asarray(groups)
    return {
        str(g): success_summary(
            success[groups == g], lengths[groups == g], None if failures is None else failures[groups == g]
        )
        for g in np.unique(groups)
    }
