import gc
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from lerobot.datasets import dataset_writer
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import ACTION, OBS_STATE

from cogail_lerobot.data.schema import DONE, ROLE_LABEL, STRATEGY_LABEL, SUCCESS
from cogail_lerobot.data.writer import (
    COGAIL_META_PATH,
    DatasetExistsError,
    load_metadata,
    load_split,
    open_dataset,
    write_dataset,
)
from cogail_lerobot.envs.fetch_quest.layout import ACTION_NAMES, HISTORY, STATE_NAMES

REPO_ID = "cogail/test_writer"


def _write(episodes, root, split=None, **kwargs):
    split = split if split is not None else {"train": list(range(len(episodes)))}
    return write_dataset(
        episodes, root, REPO_ID, 10, split, STATE_NAMES, ACTION_NAMES, progress=False, **kwargs
    )


def _leftovers(parent: Path) -> list[str]:
    gc.collect()  # LeRobot's writers flush on garbage collection; nothing may reappear then
    return sorted(os.listdir(parent)) if parent.exists() else []


def test_round_trip_keeps_values_labels_flags_tasks_and_split(tmp_path, make_episodes):
    episodes = make_episodes(6)
    split = {"train": [0, 1, 2, 3], "heldout": [4, 5]}
    root = tmp_path / "ds"
    _write(episodes, root, split, provenance={"recipe": "unit"})

    dataset = LeRobotDataset(REPO_ID, root=root)
    assert dataset.num_episodes == 6
    assert dataset.num_frames == sum(len(ep) for ep in episodes)
    assert dataset.meta.robot_type == "cogail_fetch_quest"
    assert dataset.fps == 10
    assert dataset.features[OBS_STATE]["names"] == STATE_NAMES
    assert dataset.features[ACTION]["names"] == ACTION_NAMES

    table = dataset.hf_dataset.with_format("numpy")[:]
    for i, episode in enumerate(episodes):
        rows = table["episode_index"] == i
        np.testing.assert_array_equal(table[OBS_STATE][rows], episode.states)
        np.testing.assert_array_equal(table[ACTION][rows], episode.actions)
        assert (table[STRATEGY_LABEL][rows] == episode.strategy).all()
        assert (table[ROLE_LABEL][rows] == episode.role).all()
        done, success = table[DONE][rows], table[SUCCESS][rows]
        assert done[-1] and not done[:-1].any()
        assert success[-1] == episode.success and not success[:-1].any()
        first = int(np.flatnonzero(rows)[0])
        assert dataset[first]["task"] == episode.task

    assert load_split(root) == split
    meta = load_metadata(root)
    assert [(e.strategy, e.role, e.source_id) for e in meta.episodes] == [
        (ep.strategy, ep.role, ep.source_id) for ep in episodes
    ]
    assert meta.provenance == {"recipe": "unit"}


def test_split_survives_lerobot_reloading_and_info_json_stays_standard(tmp_path, make_episodes):
    root = tmp_path / "ds"
    _write(make_episodes(2), root, {"train": [0], "heldout": [1]})
    info = json.loads((root / "meta" / "info.json").read_text())
    assert "cogail_split" not in info  # LeRobot would drop it, so it lives in meta/cogail.json
    assert open_dataset(root).num_episodes == 2
    assert load_split(root) == {"train": [0], "heldout": [1]}


def test_history_windows_load_with_padding_at_episode_start(tmp_path, make_episodes):
    episodes = make_episodes(2, steps=15)
    root = tmp_path / "ds"
    _write(episodes, root)
    deltas = [(k - HISTORY + 1) / 10 for k in range(HISTORY)]  # -0.9 .. 0.0
    dataset = LeRobotDataset(REPO_ID, root=root, delta_timestamps={OBS_STATE: deltas})

    first = dataset[0]
    assert first[OBS_STATE].shape == (HISTORY, len(STATE_NAMES))
    assert first[f"{OBS_STATE}_is_pad"].tolist() == [True] * (HISTORY - 1) + [False]

    third = dataset[2]
    assert third[f"{OBS_STATE}_is_pad"].sum() == HISTORY - 3
    np.testing.assert_array_equal(third[OBS_STATE][-3:].numpy(), episodes[0].states[:3])

    second_episode_start = len(episodes[0])
    assert dataset[second_episode_start][f"{OBS_STATE}_is_pad"][:-1].all()
    late = dataset[second_episode_start + HISTORY + 1]
    assert not late[f"{OBS_STATE}_is_pad"].any()


def test_existing_dataset_is_refused_without_overwrite_and_left_intact(tmp_path, make_episodes):
    root = tmp_path / "ds"
    _write(make_episodes(2), root)
    before = (root / COGAIL_META_PATH).read_text()
    with pytest.raises(DatasetExistsError, match="--overwrite"):
        _write(make_episodes(3), root)
    assert (root / COGAIL_META_PATH).read_text() == before


def test_overwrite_replaces_the_dataset(tmp_path, make_episodes):
    root = tmp_path / "ds"
    _write(make_episodes(2), root)
    _write(make_episodes(3), root, overwrite=True)
    assert LeRobotDataset(REPO_ID, root=root).num_episodes == 3
    assert _leftovers(tmp_path) == ["ds"]


def test_overwrite_refuses_to_delete_a_folder_that_is_not_a_dataset(tmp_path, make_episodes):
    root = tmp_path / "notes"
    root.mkdir()
    (root / "keep.txt").write_text("mine")
    with pytest.raises(DatasetExistsError, match="not a LeRobot dataset"):
        _write(make_episodes(1), root, overwrite=True)
    assert (root / "keep.txt").read_text() == "mine"


def test_non_finite_state_names_the_episode_and_leaves_nothing(tmp_path, make_episodes):
    episodes = make_episodes(4)
    episodes[2].states[5, 3] = np.nan
    with pytest.raises(ValueError, match=r"episode 2 \(source id 102\).*states.*\[5\]"):
        _write(episodes, tmp_path / "ds")
    assert _leftovers(tmp_path) == []


def test_failure_mid_write_leaves_nothing_at_root_and_no_temp_dir(tmp_path, make_episodes, monkeypatch):
    saved = []
    original = LeRobotDataset.save_episode

    def fail_on_third(self, *args, **kwargs):
        if len(saved) == 2:
            raise RuntimeError("disk full")
        saved.append(1)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(LeRobotDataset, "save_episode", fail_on_third)
    with pytest.raises(RuntimeError, match="disk full"):
        _write(make_episodes(5), tmp_path / "ds")
    assert saved == [1, 1]
    assert _leftovers(tmp_path) == []


def test_failed_overwrite_keeps_the_previous_dataset(tmp_path, make_episodes):
    root = tmp_path / "ds"
    _write(make_episodes(2), root)
    episodes = make_episodes(3)
    episodes[1].actions[0, 0] = np.inf
    with pytest.raises(ValueError, match="episode 1"):
        _write(episodes, root, overwrite=True)
    assert LeRobotDataset(REPO_ID, root=root).num_episodes == 2
    assert _leftovers(tmp_path) == ["ds"]


@pytest.mark.parametrize(
    ("split", "message"),
    [
        ({"train": [0, 1], "heldout": [1, 2]}, r"in several: \[1\]"),
        ({"train": [0]}, r"in none: \[1, 2\]"),
        ({"train": [0, 1, 2, 3]}, "outside 0..2"),
    ],
)
def test_split_must_partition_the_episodes(tmp_path, make_episodes, split, message):
    with pytest.raises(ValueError, match=message):
        _write(make_episodes(3), tmp_path / "ds", split)
    assert _leftovers(tmp_path) == []


def test_wrong_state_width_is_refused(tmp_path, make_episodes):
    episodes = make_episodes(1)
    episodes[0].states = episodes[0].states[:, :9]
    with pytest.raises(ValueError, match="10 state and 4 action names"):
        _write(episodes, tmp_path / "ds")


def test_image_embedding_shortcut_is_scoped_to_the_write(tmp_path, make_episodes):
    original = dataset_writer.embed_images
    _write(make_episodes(1), tmp_path / "ds")
    assert dataset_writer.embed_images is original


def test_load_split_of_a_plain_folder_says_how_to_build_one(tmp_path):
    with pytest.raises(FileNotFoundError, match="cogail dataset build"):
        load_split(tmp_path)


@pytest.mark.slow  # ~20 s: the viewer script imports torch and rerun in a fresh process
def test_lerobot_dataset_viz_saves_a_recording(tmp_path, make_tiny_dataset):
    root = make_tiny_dataset(num_train=1, num_heldout=1, repo_id="cogail/viz")
    out = tmp_path / "rrd"
    viz = Path(sys.executable).with_name("lerobot-dataset-viz")
    args = [str(viz), "--repo-id", "cogail/viz", "--root", str(root), "--episode-index", "0"]
    args += ["--save", "1", "--output-dir", str(out), "--batch-size", "8", "--num-workers", "0"]
    result = subprocess.run(args, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    recordings = list(out.glob("*.rrd"))
    assert len(recordings) == 1 and recordings[0].stat().st_size > 0
