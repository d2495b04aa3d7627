"""Default layouts sent with every recording, so a file opens with the right views in place.

An episode is one tab: its scene on the left; on the right its metadata, its time series (one plot per
group: actions, labels, latent codes, reward) and its events. Several episodes become several tabs on
the shared ``frame_index`` timeline.
"""

from __future__ import annotations

from collections.abc import Sequence

import rerun.blueprint as rrb

from cogail_lerobot.viz.recording import ENTITY_EVENTS, ENTITY_INFO, FRAME_INDEX
from cogail_lerobot.viz.scenes import Scene

SCENE = "scene"


def episode_layout(prefix: str, title: str, scene: Scene, series: Sequence[tuple[str, str]]) -> rrb.Container:
    """One episode's tab; ``series`` are (entity group under ``prefix``, plot title) pairs."""
    plots = [rrb.TimeSeriesView(origin=f"{prefix}/{group}", name=name) for group, name in series]
    side = rrb.Vertical(
        rrb.TextDocumentView(origin=f"{prefix}/{ENTITY_INFO}", name="episode"),
        *plots,
        rrb.TextLogView(origin=f"{prefix}/{ENTITY_EVENTS}", name="events"),
        row_shares=[2, *([2] * len(plots)), 1],
    )
    return rrb.Horizontal(scene.view(f"{prefix}/{SCENE}", title), side, column_shares=[3, 2], name=title)


def episodes_blueprint(tabs: Sequence[rrb.Container], fps: float) -> rrb.Blueprint:
    """The episodes as tabs, played back on ``frame_index`` at the data's frame rate."""
    root = tabs[0] if len(tabs) == 1 else rrb.Tabs(*tabs)
    return rrb.Blueprint(root, rrb.TimePanel(timeline=FRAME_INDEX, fps=fps), collapse_panels=False)


def latent_blueprint(codes: str, bounds: float = 1.0) -> rrb.Blueprint:
    """The strategy space as a 2D scatter over [-bounds, bounds]², with its description beside it."""
    view = rrb.Spatial2DView(
        origin=codes,
        name="strategy space (ψ codes)",
        visual_bounds=rrb.VisualBounds2D(x_range=[-bounds, bounds], y_range=[-bounds, bounds]),
    )
    layout = rrb.Horizontal(
        view, rrb.TextDocumentView(origin=ENTITY_INFO, name="codes"), column_shares=[3, 1]
    )
    return rrb.Blueprint(layout, rrb.TimePanel(timeline=FRAME_INDEX), collapse_panels=False)
