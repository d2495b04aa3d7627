"""`cogail demo` runs every stage of the main job and leaves each of its products on disk."""

from __future__ import annotations

import json

from rerun.experimental import RrdReader

from cogail_lerobot.cli import main


def test_demo_builds_trains_evaluates_and_records(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--output-dir", str(out), "--recipe", "fetch_quest_tiny", "--budget", "tiny"]) == 0
    assert (out / "dataset" / "meta" / "info.json").is_file()
    assert len(list(out.glob("episode_*.png"))) == 1
    assert (out / "train" / "checkpoints" / "last" / "pretrained_model" / "model.safetensors").is_file()
    report = json.loads((out / "eval" / "replay_eval.json").read_text())
    assert report["num_episodes"] == 4  # the tiny recipe's held-out split
    entities = {chunk.entity_path for chunk in RrdReader(out / "rollout.rrd").store().stream()}
    assert {path.split("/")[1] for path in entities if path.startswith("/rollout_")} == {
        f"rollout_{i}" for i in range(4)
    }
    assert f"rerun {out / 'rollout.rrd'}" in capsys.readouterr().out
