"""`cogail demo` runs every stage of the main job and leaves each of its products on disk."""

from __future__ import annotations

import json

import pytest
from rerun.experimental import RrdReader

from cogail_lerobot.cli import main
from cogail_lerobot.demo import SHIPPED_CHECKPOINT


def test_demo_builds_trains_evaluates_and_records(tmp_path, capsys):
    out = tmp_path / "demo"
    argv = ["demo", "--output-dir", str(out), "--recipe", "fetch_quest_tiny", "--budget", "tiny"]
    assert main([*argv, "--shipped-episodes", "1"]) == 0
    assert (out / "dataset" / "meta" / "info.json").is_file()
    assert len(list(out.glob("episode_*.png"))) == 1
    assert (out / "train" / "checkpoints" / "last" / "pretrained_model" / "model.safetensors").is_file()
    report = json.loads((out / "eval" / "replay_eval.json").read_text())
    assert report["num_episodes"] == 4  # the tiny recipe's held-out split
    entities = {chunk.entity_path for chunk in RrdReader(out / "rollout.rrd").store().stream()}
    assert {path.split("/")[1] for path in entities if path.startswith("/rollout_")} == {
        f"rollout_{i}" for i in range(4)
    }
    printed = capsys.readouterr().out
    assert f"rerun {out / 'rollout.rrd'}" in printed and f"rerun {out / 'shipped_rollout.rrd'}" in printed
    # The shipped checkpoint, played with the scripted human (one episode per strategy) and in replay.
    shipped = json.loads((out / "shipped_partner" / "results.json").read_text())["policies"][0]
    assert shipped["path"] == str(SHIPPED_CHECKPOINT) and shipped["type"] == "cogail_alpha1"
    assert set(shipped["partners"]["scripted"]["strategy"]) == {"0", "1", "2", "3"}
    assert "partner success: self-play" in printed
    assert json.loads((out / "shipped_replay" / "replay_eval.json").read_text())["num_episodes"] == 4
    assert sorted(p.name for p in (out / "shipped_pictures").iterdir()) == [
        f"rollout_{i}.png" for i in range(4)
    ]
    shipped_entities = {
        chunk.entity_path for chunk in RrdReader(out / "shipped_rollout.rrd").store().stream()
    }
    assert {path.split("/")[1] for path in shipped_entities if path.startswith("/rollout_")} == {
        f"rollout_{i}" for i in range(4)
    }


def test_demo_without_the_shipped_checkpoint_names_the_folder(tmp_path):
    argv = [
        "demo",
        "--output-dir",
        str(tmp_path / "demo"),
        "--recipe",
        "fetch_quest_tiny",
        "--budget",
        "tiny",
    ]
    with pytest.raises(SystemExit, match="no shipped checkpoint at .*missing"):
        main([*argv, "--shipped", str(tmp_path / "nowhere")])
