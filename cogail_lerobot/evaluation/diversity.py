"""The diversity of a co-policy's strategy code: in self-play over a grid of codes z, the share of codes
whose robot plays each strategy (``cogail eval partner`` and ``cogail reproduce fig2`` report it).

Co-GAIL's code exists to select a strategy; a co-policy that plays one strategy for every code has
collapsed, whatever its success rate or however separable ψ's codes of the demonstrations are.
"""

from __future__ import annotations

import numpy as np

from cogail_lerobot.envs.simulators import TrainingEnv
from cogail_lerobot.evaluation.interactive import play
from cogail_lerobot.experts.fetch_quest import NUM_STRATEGIES
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy

DIVERSITY_CODES = 64
"""Codes of the self-play grid the diversity measure plays (8 x 8 for the 2-D code)."""
DIVERSITY_SPAN = 0.9
"""The grid covers [-DIVERSITY_SPAN, DIVERSITY_SPAN] on every axis of the code."""


def strategy_shares(played: np.ndarray) -> dict[str, float]:
    """Share of episodes whose robot played each strategy (``InteractiveResult.played_strategy``), and of
    those where it never held a diamond ("none")."""
    shares = {str(s): float((played == s).mean()) for s in range(NUM_STRATEGIES)}
    return shares | {"none": float((played < 0).mean())}


def code_grid(latent_dim: int, max_codes: int = DIVERSITY_CODES, span: float = DIVERSITY_SPAN) -> np.ndarray:
    """(n, d) codes on an even grid over [-span, span]^d, as many points per axis as ``max_codes`` allows
    (8 x 8 for the 2-D code)."""
    per_axis = max(2, int(round(max_codes ** (1 / latent_dim))))
    while per_axis**latent_dim > max_codes and per_axis > 2:
        per_axis -= 1
    axis = np.linspace(-span, span, per_axis)
    grid = np.meshgrid(*([axis] * latent_dim), indexing="ij")
    return np.stack(grid, axis=-1).reshape(-1, latent_dim).astype(np.float32)


def strategy_diversity(policy: CogailPolicy | None, env: TrainingEnv, max_steps: int) -> dict:
    """Self-play over a grid of codes z: the share of codes whose robot plays each strategy.

    Co-GAIL's code exists to select a strategy; a co-policy that plays one strategy for every code has
    collapsed, whatever its success rate. ``min_share`` is the share of the least played strategy.
    """
    if policy is None:
        return {"skipped": "the scripted robot has no strategy code"}
    if not policy.config.latent_dim:
        return {"skipped": f"{policy.config.type} has no strategy code"}
    if not env.end_tells_strategy:
        return {"skipped": f"an episode's end in {env.name} does not say which strategy the robot played"}
    codes = code_grid(policy.config.latent_dim)
    result = play(policy, None, len(codes), prior_codes=codes, max_steps=max_steps)
    shares = strategy_shares(result.played_strategy)
    return {
        "codes": len(codes),
        "span": DIVERSITY_SPAN,
        "share": shares,
        "min_share": min(shares[str(s)] for s in range(NUM_STRATEGIES)),
        "success_rate": result.success_rate,
    }
