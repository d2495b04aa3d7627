"""``cogail viz dataset``: what a dataset recording holds, read back with rerun's reader, and bad input."""

from __future__ import annotations

import json

import numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import ACTION, OBS_STATE

from cogail_lerobot.data.writer import COGAIL_META_PATH, open_dataset, write_dataset
from cogail_lerobot.envs.fetch_quest.layout import ACTION_NAMES, STATE_NAMES
from cogail_lerobot.experts.fetch_quest import demonstrate
from cogail_lerobot.viz import commands, scene_fetch


def _episode_columns(root, index: int) -> dict[str, np.ndarray]:
    data = open_dataset(root).hf_dataset.with_format("numpy")[:]
    rows = data["episode_index"] == index
    return {key: np.asarray(value)[rows] for key, value in data.items()}


def _record(root, out, *extra: str) -> int:
    return commands.main(["dataset", "--dataset.root", str(root), *extra, "--save", str(out)])


def test_recording_holds_each_episodes_scene_series_labels_and_metadata(
    make_tiny_dataset, read_rrd, tmp_path
):
    root = make_tiny_dataset(num_train=3, num_heldout=2)
    out = tmp_path / "episodes.rrd"
    assert _record(root, out, "--episode", "1", "4") == 0
    rec = read_rrd(out)

    assert {e.split("/")[0] for e in rec.entities if e.startswith("episode_")} == {"episode_1", "episode_4"}
    for index in (1, 4):
        data, p = _episode_columns(root, index), f"episode_{index}"
        length = len(data["frame_index"])
        states = data[OBS_STATE].astype(np.float64)
        times, human = rec.points(f"{p}/scene/agents/human", "Points2D:positions")
        np.testing.assert_array_equal(times, data["frame_index"])
        np.testing.assert_allclose(human, states[:, 0:2] * 10 + 0.5, atol=1e-5)
        _, robot = rec.points(f"{p}/scene/agents/robot", "Points2D:positions")
        np.testing.assert_allclose(robot, states[:, 2:4] * 10 + 0.5, atol=1e-5)
        _, d0 = rec.points(f"{p}/scene/diamonds/D0", "Points2D:positions")
        np.testing.assert_allclose(d0, states[:, 6:8] * 10 + 0.5, atol=1e-5)
        _, d1 = rec.points(f"{p}/scene/diamonds/D1", "Points2D:positions")
        np.testing.assert_allclose(d1, states[:, 4:6] * 10 + 0.5, atol=1e-5)
        stamps, _ = rec.column(f"{p}/scene/agents/human", "Points2D:positions", timeline="timestamp")
        # The `timestamp` timeline holds nanoseconds, as LeRobot's does; the dataset stores seconds.
        np.testing.assert_allclose(stamps / 1e9, data["timestamp"], atol=1e-6)

        _, trails = rec.column(f"{p}/scene/trails/human", "LineStrips2D:strips")
        assert [len(t[0]) for t in trails] == list(range(1, length + 1))
        np.testing.assert_allclose(trails[-1][0], human, atol=1e-5)

        for column, name in enumerate(ACTION_NAMES):
            times, values = rec.scalars(f"{p}/action/{name}")
            assert len(times) == length
            np.testing.assert_allclose(values, data[ACTION][:, column], atol=1e-6)
        _, strategy = rec.scalars(f"{p}/labels/strategy")
        _, role = rec.scalars(f"{p}/labels/role")
        np.testing.assert_array_equal(strategy, data["strategy_label"].reshape(-1))
        np.testing.assert_array_equal(role, data["role_label"].reshape(-1))

        info = rec.static(f"{p}/info", "TextDocument:text")[0]
        record = json.loads((root / COGAIL_META_PATH).read_text())["episodes"][index]
        for key in ("strategy", "role", "success", "length"):
            assert f"| {key} | {record[key]} |" in info
        assert ("| split | heldout |" in info) == (index >= 3)
        (_,), (end,) = rec.column(f"{p}/events", "TextLog:text")
        assert end[0] == ("episode ends: success" if record["success"] else "episode ends without success")

    assert {("2D", "episode_1/scene"), ("2D", "episode_4/scene")} <= rec.views
    assert {("TimeSeries", "episode_4/action"), ("TimeSeries", "episode_4/labels")} <= rec.views
    assert ("TextDocument", "episode_1/info") in rec.views


def test_doors_and_carried_diamonds_follow_a_scripted_episode(read_rrd, tmp_path):
    (episode,) = demonstrate([0], [3])  # strategy 0: the human fetches D0, first
    assert episode.success
    root = tmp_path / "scripted"
    write_dataset(
        [episode], root, "cogail/scripted", 10, {"train": [0]}, STATE_NAMES, ACTION_NAMES, progress=False
    )
    out = tmp_path / "scripted.rrd"
    assert _record(root, out) == 0
    rec = read_rrd(out)

    for door, column in ((0, STATE_NAMES.index("door0_open")), (1, STATE_NAMES.index("door1_open"))):
        _, labels = rec.column(f"episode_0/scene/doors/door{door}", "Boxes2D:labels")
        is_open = episode.states[:, column] > 0.5
        assert is_open.any() and not is_open.all()
        assert [label[0] for label in labels] == [f"door {door} {'open' if o else 'closed'}" for o in is_open]
    _, d0_labels = rec.column("episode_0/scene/diamonds/D0", "Points2D:labels")
    _, d0 = rec.points("episode_0/scene/diamonds/D0", "Points2D:positions")
    _, human = rec.points("episode_0/scene/agents/human", "Points2D:positions")
    carried = np.array([label[0] == "D0 (human)" for label in d0_labels])
    # The human picks D0 up in its pocket and carries it to the flag at (8, 8): the last frame is one
    # step (at most 0.9 cells) before it.
    assert carried.any() and carried[-1]
    np.testing.assert_allclose(d0[carried], human[carried], atol=0.11)
    np.testing.assert_allclose(d0[-1], [8.5, 8.5], atol=0.9)
    np.testing.assert_array_equal(scene_fetch.holders(episode.states)[:, 0, 0], carried)
    _, events = rec.column("episode_0/events", "TextLog:text")
    assert events == [["episode ends: success"]]


def test_split_records_every_episode_of_the_split(make_tiny_dataset, read_rrd, tmp_path):
    root = make_tiny_dataset(num_train=2, num_heldout=3)
    out = tmp_path / "heldout.rrd"
    assert _record(root, out, "--split", "heldout") == 0
    episodes = {e.split("/")[0] for e in read_rrd(out).entities if e.startswith("episode_")}
    assert episodes == {"episode_2", "episode_3", "episode_4"}


def test_default_file_lands_in_the_output_dir_with_no_partial_file(make_tiny_dataset, read_rrd, tmp_path):
    root = make_tiny_dataset(num_train=2, num_heldout=1)
    out_dir = tmp_path / "out"
    code = commands.main(
        ["dataset", "--dataset.root", str(root), "--episode", "2", "--output-dir", str(out_dir)]
    )
    assert code == 0
    assert sorted(p.name for p in out_dir.iterdir()) == [f"{root.name}_episode_2.rrd"]
    assert "episode_2/scene/walls" in read_rrd(out_dir / f"{root.name}_episode_2.rrd").entities


def test_wrong_episode_index_names_the_valid_range_and_writes_nothing(make_tiny_dataset, tmp_path, capsys):
    root = make_tiny_dataset(num_train=2, num_heldout=1)
    out = tmp_path / "out" / "x.rrd"
    assert _record(root, out, "--episode", "0", "7") == 2
    err = capsys.readouterr().err
    assert "episodes 0..2" in err and "[7]" in err
    assert not out.parent.exists() or not any(out.parent.iterdir())


def test_unknown_split_is_refused_with_the_splits_there_are(make_tiny_dataset, tmp_path, capsys):
    root = make_tiny_dataset(num_train=2, num_heldout=1)
    assert _record(root, tmp_path / "x.rrd", "--split", "test") == 2
    assert "no split 'test'" in capsys.readouterr().err


def test_failure_while_logging_leaves_no_file(make_tiny_dataset, tmp_path, monkeypatch):
    root = make_tiny_dataset(num_train=2, num_heldout=0)

    def broken(*args, **kwargs):
        raise ValueError("broken scene")

    monkeypatch.setattr(scene_fetch.FetchQuestScene, "log_frames", broken)
    out_dir = tmp_path / "out"
    assert _record(root, out_dir / "x.rrd") == 2
    assert list(out_dir.iterdir()) == []


def test_dataset_without_labels_is_refused_naming_the_missing_features(tmp_path, capsys):
    root = tmp_path / "plain"
    features = {
        OBS_STATE: {"dtype": "float32", "shape": (10,), "names": STATE_NAMES},
        ACTION: {"dtype": "float32", "shape": (4,), "names": ACTION_NAMES},
    }
    dataset = LeRobotDataset.create("someone/plain", fps=10, features=features, root=root, use_videos=False)
    for _ in range(3):
        dataset.add_frame(
            {OBS_STATE: np.zeros(10, np.float32), ACTION: np.zeros(4, np.float32), "task": "fetch"}
        )
    dataset.save_episode()
    dataset.finalize()
    meta = {"repo_id": "someone/plain", "cogail_split": {"train": [0]}, "episodes": []}
    (root / COGAIL_META_PATH).write_text(json.dumps(meta))

    assert _record(root, tmp_path / "x.rrd") == 2
    err = capsys.readouterr().err
    assert "['strategy_label', 'role_label']" in err and "cogail dataset build" in err


def test_dataset_of_another_task_is_refused_naming_the_state_a_scene_needs(make_episodes, tmp_path, capsys):
    episodes = make_episodes(2)
    for episode in episodes:
        episode.states = episode.states[:, :6]
    names = [f"joint_{i}" for i in range(6)]
    root = tmp_path / "other"
    write_dataset(episodes, root, "cogail/other", 10, {"train": [0, 1]}, names, ACTION_NAMES, progress=False)
    assert _record(root, tmp_path / "x.rrd") == 2
    err = capsys.readouterr().err
    assert "joint_0" in err and "human_col" in err
