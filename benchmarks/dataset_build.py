"""Build time of the default Fetch-Quest dataset (demonstrations + LeRobotDataset writing).

Prints a final JSON line: total seconds, the share spent generating demonstrations, frames per second.
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

from cogail_lerobot.data.recipes import build_dataset, load_recipe
from cogail_lerobot.experts.fetch_quest import demonstrate


def main() -> None:
    recipe = load_recipe("fetch_quest")
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        dataset = build_dataset(recipe, root=Path(tmp) / "fetch_quest", progress=False)
        total = time.perf_counter() - start
        frames, episodes = dataset.meta.total_frames, dataset.meta.total_episodes
    n = episodes
    start = time.perf_counter()
    demonstrate([i % 4 for i in range(n)], list(range(n)))
    demos = time.perf_counter() - start
    print(
        f"default recipe: {episodes} episodes, {frames} frames in {total:.2f} s"
        f" ({demos:.2f} s of demonstrations)"
    )
    print(
        json.dumps(
            {
                "build_s": round(total, 2),
                "demonstrations_s": round(demos, 2),
                "episodes": episodes,
                "frames": frames,
                "frames_per_s": round(frames / total),
            }
        )
    )


if __name__ == "__main__":
    main()
