"""Per-update training metrics on disk (``metrics.jsonl``) and the learning curve drawn from them.

LeRobot logs to wandb when asked; a run also keeps its own plain record so that a curve can be drawn
(and compared across runs) without any service.
"""

from __future__ import annotations

import json
from pathlib import Path

METRICS_FILE = "metrics.jsonl"
CURVE_FILE = "learning_curve.png"


class MetricsLog:
    """Appends one JSON line per update; on resume, drops lines past the update being resumed from."""

    def __init__(self, output_dir: str | Path, resume_from_update: int):
        self.path = Path(output_dir) / METRICS_FILE
        self.path.parent.mkdir(parents=True, exist_ok=True)
        kept = [row for row in read_metrics(self.path) if row["update"] <= resume_from_update]
        self.path.write_text("".join(json.dumps(row) + "\n" for row in kept))

    def append(self, update: int, env_steps: int, metrics: dict[str, float]) -> None:
        row = {"update": update, "env_steps": env_steps, **{k: float(v) for k, v in metrics.items()}}
        with self.path.open("a") as f:
            f.write(json.dumps(row) + "\n")


def read_metrics(path: str | Path) -> list[dict]:
    path = Path(path)
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def plot_learning_curve(metrics_path: str | Path, png_path: str | Path, title: str = "") -> Path:
    """Self-play and replay success against env steps, discriminator accuracy beside them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = read_metrics(metrics_path)
    if not rows:
        raise ValueError(f"No metrics in {metrics_path}; train first (`cogail train ...`).")
    steps = [r["env_steps"] / 1e6 for r in rows]
    fig, (ax, ax_disc) = plt.subplots(1, 2, figsize=(11, 4))
    ax.plot(steps, [r["selfplay_success"] for r in rows], color="0.6", lw=1, label="self-play success")
    replay = [(r["env_steps"] / 1e6, r["replay_success"]) for r in rows if "replay_success" in r]
    if replay:
        ax.plot(*zip(*replay, strict=True), "o-", color="C1", label="replay success (held-out demos)")
    ax.set(xlabel="env steps (millions)", ylabel="success rate", ylim=(-0.02, 1.02), title=title)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left")
    ax_disc.plot(steps, [r["disc_accuracy"] for r in rows], color="C0")
    ax_disc.set(xlabel="env steps (millions)", ylabel="discriminator accuracy", ylim=(0.4, 1.0))
    ax_disc.grid(alpha=0.3)
    fig.tight_layout()
    png_path = Path(png_path)
    png_path.parent.mkdir(parents=True, exist_ok=True)
    partial = png_path.with_name(png_path.name + ".partial.png")
    fig.savefig(partial, dpi=120)
    plt.close(fig)
    partial.replace(png_path)
    return png_path
