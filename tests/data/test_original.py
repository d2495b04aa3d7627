from pathlib import Path

import numpy as np
import pytest
import yaml

from cogail_lerobot.data.metadata import load_metadata, load_split
from cogail_lerobot.data.original import (
    OriginalFormatError,
    demo_role,
    original_episodes,
    read_demo,
)
from cogail_lerobot.data.recipes import build_dataset, load_recipe
from cogail_lerobot.data.writer import open_dataset
from cogail_lerobot.experts.fetch_quest import demonstrate


def _write(folder: Path, demo_id: int, lines: list[str]) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{demo_id}.txt"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_lines_become_frames_with_the_next_lines_action(tmp_path, record_original):
    episode = demonstrate([2], seeds=[3])[0]
    states, actions, lines = record_original(episode)
    # A recorder repeats a line while nobody moves; the converter keeps the first of each run.
    repeat = [*range(6), 5, *range(6, len(lines))]
    states, actions, lines = states[repeat], actions[repeat], [lines[i] for i in repeat]
    path = _write(tmp_path, 7, lines)
    kept = [i for i in range(len(lines)) if i == 0 or lines[i] != lines[i - 1]]
    [converted], split = original_episodes(tmp_path, {"train": [7]}, {7: 3})
    assert split == {"train": [0]}
    assert len(converted) == len(read_demo(path)) - 1 == len(kept) - 1
    np.testing.assert_array_equal(converted.states, states[kept[:-1]])
    np.testing.assert_array_equal(converted.actions, actions[kept[1:]])
    assert (converted.strategy, converted.role, converted.source_id) == (3, 0, 7)
    assert converted.success


def test_consecutive_duplicate_lines_are_dropped(tmp_path, make_episodes, record_original):
    lines = record_original(make_episodes(1, steps=10)[0])[2]
    repeated = lines[:3] + [lines[2], lines[2]] + lines[3:] + [lines[-1]]
    _write(tmp_path, 0, repeated)
    rows = read_demo(tmp_path / "0.txt")
    assert len(rows) == len(lines)
    assert not (rows[1:] == rows[:-1]).all(axis=1).any()


def test_role_and_success_are_read_off_the_data(tmp_path, record_original):
    strategies = [0, 1, 2, 3]
    episodes = demonstrate(strategies, seeds=[11, 12, 13, 14])
    assert all(ep.success for ep in episodes)
    for demo_id, episode in enumerate(episodes):
        _write(tmp_path, demo_id, record_original(episode)[2])
    converted, _ = original_episodes(tmp_path, {"train": [0, 1, 2, 3]}, dict.fromkeys(range(4), 0))
    assert [ep.role for ep in converted] == [s % 2 for s in strategies]
    assert all(ep.success for ep in converted)


def test_a_demo_cut_short_is_not_a_success(tmp_path, record_original):
    episode = demonstrate([0], seeds=[5])[0]
    _write(tmp_path, 0, record_original(episode)[2][:-3])
    [converted], _ = original_episodes(tmp_path, {"train": [0]}, {0: 0})
    assert not converted.success


def test_role_tie_counts_for_the_human_and_no_contact_is_none():
    states = np.zeros((3, 10))
    states[:, 4:8] = [8, 2, 1, 7]  # both diamonds far from the agents at (0, 0)
    assert demo_role(states) is None
    states[2, 0:4] = [8, 2, 1, 7]  # both agents reach a diamond on the same frame
    assert demo_role(states) == 0
    states[1, 2:4] = [1, 7]
    assert demo_role(states) == 1


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("1 2 3", "found 3 values, expected 14 space-separated numbers"),
        (" ".join(["0.5"] * 13 + ["x"]), "could not convert string to float: 'x'; expected 14"),
        (" ".join(["0.5"] * 12 + ["nan", "0"]), "non-finite value 'nan' in column 13"),
        (" ".join(["0.5"] * 14 + ["1"]), "found 15 values"),
    ],
)
def test_bad_line_names_file_line_and_expectation(tmp_path, make_episodes, line, message, record_original):
    lines = record_original(make_episodes(1, steps=5)[0])[2]
    lines.insert(3, line)
    path = _write(tmp_path, 4, lines)
    with pytest.raises(OriginalFormatError, match=rf"{path}:4: .*{message}"):
        read_demo(path)


def test_blank_line_inside_a_demo_is_refused(tmp_path, make_episodes, record_original):
    lines = record_original(make_episodes(1, steps=5)[0])[2]
    path = _write(tmp_path, 0, lines[:2] + [""] + lines[2:])
    with pytest.raises(OriginalFormatError, match=rf"{path}:3: blank line"):
        read_demo(path)


def test_single_distinct_line_is_refused(tmp_path, make_episodes, record_original):
    line = record_original(make_episodes(1, steps=5)[0])[2][0]
    path = _write(tmp_path, 0, [line, line])
    with pytest.raises(OriginalFormatError, match="1 distinct line"):
        read_demo(path)


def test_missing_demo_files_are_listed(tmp_path, make_episodes, record_original):
    _write(tmp_path, 0, record_original(make_episodes(1, steps=5)[0])[2])
    with pytest.raises(FileNotFoundError, match=r"missing demo files 1\.txt, 2\.txt \(2 of"):
        original_episodes(tmp_path, {"train": [0], "heldout": [1, 2]}, {0: 0, 1: 0, 2: 0})


def test_default_recipe_has_cogail_split_and_three_label_merge():
    recipe = load_recipe("cogail_original_fetch")
    ids = recipe.split_ids()
    assert ids["train"] == [*range(0, 40), *range(100, 140), *range(150, 190)]
    assert ids["heldout"] == [*range(60, 100), *range(140, 150), *range(190, 200)]
    labels = recipe.strategy_labels()
    assert [labels[i] for i in (0, 99, 100, 149, 150, 199)] == [0, 0, 1, 1, 2, 2]


def test_original_recipe_builds_a_labelled_split_dataset(tmp_path, record_original):
    episodes = demonstrate([0, 1, 3], seeds=[1, 2, 3])
    src = tmp_path / "demos"
    for demo_id, episode in zip([3, 150, 120], episodes, strict=True):
        _write(src, demo_id, record_original(episode)[2])
    recipe_path = tmp_path / "mini.yaml"
    recipe_path.write_text(
        yaml.safe_dump(
            {
                "name": "mini",
                "repo_id": "cogail/mini_original",
                "source": "original",
                "src": str(src),
                "splits": {"train": [[3, 3], [150, 150]], "heldout": [[120, 120]]},
                "strategy_groups": [{"ids": [0, 99], "label": 0}, {"ids": [100, 199], "label": 5}],
            },
            sort_keys=False,
        )
    )
    root = tmp_path / "ds"
    dataset = build_dataset(load_recipe(recipe_path), root=root, progress=False)
    assert dataset.num_episodes == 3
    assert load_split(root) == {"train": [0, 1], "heldout": [2]}
    records = load_metadata(root).episodes
    assert [(r.source_id, r.strategy, r.role) for r in records] == [
        (3, 0, 0),
        (150, 5, 1),
        (120, 5, 1),
    ]
    assert open_dataset(root).num_frames == sum(r.length for r in records)
