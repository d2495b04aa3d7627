"""Reward scaling by the running standard deviation of the discounted return, as the original does.

The discriminator's logit has no fixed scale and drifts as the discriminator trains; dividing it by the
spread of the return it induces keeps the critic's targets and PPO's advantages in a steady range. The
mean is not subtracted: the sign of the reward says "looks like the expert", and shifting it would
change how long episodes are worth living.
"""

from __future__ import annotations

import numpy as np


class RunningMeanStd:
    """Mean and variance of a stream of scalars, merged batch by batch (Chan et al.'s parallel update).

    Starts from mean 0, variance 1 with a tiny pseudo-count, so the first batch almost replaces them.
    """

    def __init__(self, epsilon: float = 1e-4):
        self.mean, self.var, self.count = 0.0, 1.0, epsilon

    def update(self, values: np.ndarray) -> None:
        values = np.asarray(values, dtype=np.float64).reshape(-1)
        if values.size == 0:
            return
        batch_mean, batch_var, batch_count = values.mean(), values.var(), values.size
        delta = batch_mean - self.mean
        total = self.count + batch_count
        m2 = self.var * self.count + batch_var * batch_count + delta**2 * self.count * batch_count / total
        self.mean = float(self.mean + delta * batch_count / total)
        self.var = float(m2 / total)
        self.count = float(total)

    def state_dict(self) -> dict[str, float]:
        return {"mean": self.mean, "var": self.var, "count": self.count}

    def load_state_dict(self, state: dict[str, float]) -> None:
        self.mean, self.var, self.count = float(state["mean"]), float(state["var"]), float(state["count"])


class ReturnScaler:
    """Divides rewards by the running std of each episode stream's discounted return.

    Args:
        num_envs: Episode streams; each keeps its own discounted return across updates.
        gamma: Discount of that return (the training discount).
    """

    def __init__(self, num_envs: int, gamma: float):
        self.gamma = gamma
        self.returns = np.zeros(num_envs, dtype=np.float64)
        self.stats = RunningMeanStd()

    def __call__(self, rewards: np.ndarray, dones: np.ndarray) -> np.ndarray:
        """Scale a (T, N) block of rewards; ``dones[t]`` ends the return of the streams it marks."""
        seen = np.empty(rewards.shape, dtype=np.float64)
        for t in range(rewards.shape[0]):
            self.returns = self.returns * self.gamma + rewards[t]
            seen[t] = self.returns
            self.returns[dones[t]] = 0.0
        # One merge of the whole block equals T merges of its rows (the parallel update is exact).
        self.stats.update(seen)
        return (rewards / np.sqrt(self.stats.var + 1e-8)).astype(np.float32)

    def state_dict(self) -> dict:
        return {"returns": self.returns.copy(), **self.stats.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.returns = np.asarray(state["returns"], dtype=np.float64).copy()
        self.stats.load_state_dict(state)
