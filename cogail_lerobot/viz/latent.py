"""The strategy space in rerun: ψ's code at every frame of held-out demos, coloured by strategy label.

At each frame ψ reads what it reads during training and replay: the K-frame history ending at that frame
(zero-padded before the episode start) and the human's recorded action of that frame. All codes are
drawn at once as a scatter, one entity per episode (hovering a point names its episode and frame), with
the strategy labels as rerun classes so the legend and colours come from one annotation context. On the
``frame_index`` timeline a larger marker per episode shows the code of the current frame, so scrubbing
shows how the code settles as the episode unfolds (the paper's Fig. 2 / Fig. 6 are the scatter).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr
from torch import nn

from cogail_lerobot.evaluation.codes import psi_codes
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy
from cogail_lerobot.viz.blueprint import latent_blueprint
from cogail_lerobot.viz.dataset import EpisodeFrames
from cogail_lerobot.viz.recording import ENTITY_INFO, Output, frame_times, log_info, open_recording

CODES = "codes"
STRATEGY_COLORS = (
    (230, 25, 75),
    (60, 180, 75),
    (0, 130, 200),
    (245, 130, 48),
    (145, 30, 180),
    (70, 240, 240),
)
_POINT_RADIUS, _MARKER_RADIUS = 0.012, 0.04


def check_latent(policy: nn.Module, where: str) -> CogailPolicy:
    """The policy, after making sure it has a 2-D strategy code to plot."""
    if not isinstance(policy, CogailPolicy):
        raise ValueError(f"{where} is a {type(policy).__name__}, which has no strategy code ψ.")
    if not policy.recognises_codes:
        raise ValueError(
            f"{where} ({policy.name}) has no strategy code (latent_dim = 0), so there is no strategy space "
            "to show; pass a cogail, cogail_alpha1, ma_infogail or cogail_diayn checkpoint."
        )
    if policy.config.latent_dim != 2:
        raise ValueError(
            f"{where} has a {policy.config.latent_dim}-D strategy code; the strategy-space view plots 2-D "
            "codes (the paper's setting, latent_dim = 2)."
        )
    return policy


def record_latent(
    policy: CogailPolicy,
    episodes: Sequence[EpisodeFrames],
    output: Output,
    application_id: str,
    describe: dict[str, object],
) -> list[np.ndarray]:
    """Record ψ's codes of ``episodes`` to ``output``; returns them, per episode."""
    check_latent(policy, str(describe.get("policy", "the policy")))
    codes = psi_codes(policy, episodes)
    strategies = sorted({int(e.strategy[0]) for e in episodes})
    with open_recording(application_id, latent_blueprint(CODES), output) as rec:
        rec.log(
            CODES,
            rr.AnnotationContext(
                [(k, f"strategy {k}", STRATEGY_COLORS[k % len(STRATEGY_COLORS)]) for k in strategies]
            ),
            static=True,
        )
        for episode, code in zip(episodes, codes, strict=True):
            rec.log(
                f"{CODES}/episode_{episode.index}",
                rr.Points2D(code, class_ids=episode.strategy, radii=_POINT_RADIUS),
                static=True,
            )
            marker = f"{CODES}/now/episode_{episode.index}"
            rec.log(marker, rr.Points2D.from_fields(radii=_MARKER_RADIUS), static=True)
            rec.send_columns(
                marker,
                indexes=frame_times(episode.frame_index, episode.timestamp),
                columns=rr.Points2D.columns(positions=code, class_ids=episode.strategy),
            )
        counts = {k: sum(int(e.strategy[0]) == k for e in episodes) for k in strategies}
        log_info(
            rec,
            ENTITY_INFO,
            "ψ codes of demonstrations",
            {
                **describe,
                "episodes": len(episodes),
                "frames": sum(len(e) for e in episodes),
                **{f"strategy {k} episodes": count for k, count in counts.items()},
            },
        )
    return codes
