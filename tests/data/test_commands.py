import os
from pathlib import Path

import pytest
import yaml
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from cogail_lerobot import cli
from cogail_lerobot.data import recipes
from cogail_lerobot.data.commands import main
from cogail_lerobot.data.metadata import load_metadata, load_split
from cogail_lerobot.data.recipes import Recipe, build_dataset, load_recipe, summarize
from cogail_lerobot.experts import fetch_quest

TINY = "fetch_quest_tiny"


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    return err


def test_default_recipe_follows_cogail_counts():
    recipe = load_recipe("fetch_quest")
    assert (recipe.repo_id, recipe.source, recipe.fps) == ("cogail/fetch_quest", "scripted", 10)
    assert recipe.episodes == {"train": [20, 20, 40, 40], "heldout": [20, 20, 10, 10]}


def test_build_writes_the_recipe_split_and_prints_the_summary(tmp_path, capsys):
    root = tmp_path / "tiny"
    assert main(["build", TINY, "--root", str(root), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "cogail/fetch_quest_tiny" in out and "train" in out and "heldout" in out
    assert "failed demonstrations dropped and replaced by the next seed: train 0, heldout 0" in out

    split = load_split(root)
    assert split == {"train": [0, 1, 2, 3], "heldout": [4, 5, 6, 7]}
    records = load_metadata(root).episodes
    assert [r.strategy for r in records] == [0, 1, 2, 3] * 2
    assert [r.role for r in records] == [0, 1, 0, 1] * 2
    assert all(r.success for r in records)
    train_seeds = {records[i].source_id for i in split["train"]}
    heldout_seeds = {records[i].source_id for i in split["heldout"]}
    assert not train_seeds & heldout_seeds

    dataset = LeRobotDataset("cogail/fetch_quest_tiny", root=root)
    assert dataset.num_episodes == 8
    assert dataset.num_frames == sum(r.length for r in records)


def test_build_without_root_lands_where_lerobot_looks(isolated_hf_home):
    dataset = build_dataset(load_recipe(TINY), repo_id="someone/tiny", progress=False)
    expected = Path(os.environ["HF_LEROBOT_HOME"]) / "someone" / "tiny"
    assert dataset.root == expected
    assert load_metadata(expected).repo_id == "someone/tiny"


def test_building_again_needs_overwrite(tmp_path, capsys):
    root = str(tmp_path / "tiny")
    assert main(["build", TINY, "--root", root, "--quiet"]) == 0
    capsys.readouterr()
    assert main(["build", TINY, "--root", root, "--quiet"]) == 2
    assert "--overwrite" in _one_line_error(capsys)
    assert main(["build", TINY, "--root", root, "--quiet", "--overwrite"]) == 0


def test_unknown_recipe_lists_the_available_ones(capsys):
    assert main(["build", "no_such_recipe"]) == 2
    err = _one_line_error(capsys)
    assert "no_such_recipe" in err
    for name in ("fetch_quest", "fetch_quest_tiny", "cogail_original_fetch"):
        assert name in err


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"episode": {"train": [1, 1, 1, 1]}}, "unknown fields \\['episode'\\]"),
        ({"episodes": {"train": [1, 1, 1]}}, "must list 4 non-negative counts"),
        ({"episodes": {"train": [1, 1, 1, 1]}, "source": "video"}, "source must be one of"),
    ],
)
def test_bad_recipe_fields_are_named(tmp_path, fields, message):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"name": "bad", "repo_id": "x/bad", "source": "scripted", **fields}))
    with pytest.raises(ValueError, match=message):
        load_recipe(path)


def test_failed_demonstrations_are_replaced_by_the_next_seed(tmp_path, monkeypatch):
    real = fetch_quest.demonstrate
    failing_seed = recipes.SEED_BLOCK  # the first held-out seed of a seed-0 recipe

    def demonstrate(strategies, seeds, max_steps=300):
        episodes = real(strategies, seeds, max_steps)
        for episode, seed in zip(episodes, seeds, strict=True):
            episode.success = episode.success and seed != failing_seed
        return episodes

    monkeypatch.setattr(fetch_quest, "demonstrate", demonstrate)
    root = tmp_path / "tiny"
    build_dataset(load_recipe(TINY), root=root, progress=False)
    meta = load_metadata(root)
    assert meta.provenance["dropped"] == {"train": [0, 0, 0, 0], "heldout": [1, 0, 0, 0]}
    heldout = [meta.records[i] for i in meta.split["heldout"]]
    assert failing_seed not in {r.source_id for r in heldout}
    assert heldout[0].strategy == 0 and all(r.success for r in heldout)
    assert "heldout 1" in summarize(root)


def test_a_strategy_that_never_succeeds_is_an_error(tmp_path, monkeypatch):
    real = fetch_quest.demonstrate

    def demonstrate(strategies, seeds, max_steps=300):
        episodes = real(strategies, seeds, max_steps)
        for episode in episodes:
            episode.success = episode.success and episode.strategy != 2
        return episodes

    monkeypatch.setattr(fetch_quest, "demonstrate", demonstrate)
    with pytest.raises(RuntimeError, match=r"\('train', 2\).*raise max_steps"):
        build_dataset(load_recipe(TINY), root=tmp_path / "tiny", progress=False)
    assert not (tmp_path / "tiny").exists()


def test_recipe_seeds_are_disjoint_across_splits_and_recipe_seeds():
    def seeds(seed: int) -> dict[str, set[int]]:
        recipe = Recipe(
            name="s", repo_id="x/s", source="scripted", seed=seed, episodes=load_recipe(TINY).episodes
        )
        episodes, split, _ = recipes._scripted_episodes(recipe)
        return {name: {episodes[i].source_id for i in indices} for name, indices in split.items()}

    first, second = seeds(0), seeds(1)
    everything = [first["train"], first["heldout"], second["train"], second["heldout"]]
    assert sum(len(s) for s in everything) == len(set().union(*everything))


def test_info_prints_the_summary(make_tiny_dataset, capsys):
    root = make_tiny_dataset(num_train=3, num_heldout=2)
    assert main(["info", "--root", str(root)]) == 0
    out = capsys.readouterr().out
    rows = {line.split()[0]: line.split() for line in out.splitlines()[3:]}
    assert rows["train"][1] == "3" and rows["heldout"][1] == "2" and rows["all"][1] == "5"
    assert rows["train"][4] == "67%"  # synthetic episodes alternate success, starting with a success
    assert "10 fps" in out


def test_info_on_a_folder_that_is_no_dataset_is_a_one_line_error(tmp_path, capsys):
    assert main(["info", "--root", str(tmp_path)]) == 2
    assert "cogail dataset build" in _one_line_error(capsys)


def _write_original_demos(folder: Path, ids: list[int], record_original) -> None:
    """Demo files in Co-GAIL's format from scripted episodes."""
    folder.mkdir(parents=True, exist_ok=True)
    episodes = fetch_quest.demonstrate([i % 4 for i in range(len(ids))], seeds=ids)
    for demo_id, episode in zip(ids, episodes, strict=True):
        (folder / f"{demo_id}.txt").write_text("\n".join(record_original(episode)[2]) + "\n")


def _mini_original_recipe(tmp_path: Path) -> Path:
    path = tmp_path / "mini_original.yaml"
    fields = {
        "name": "mini_original",
        "repo_id": "cogail/mini_original",
        "source": "original",
        "splits": {"train": [[0, 2]], "heldout": [[60, 60]]},
        "strategy_groups": [{"ids": [0, 99], "label": 0}],
    }
    path.write_text(yaml.safe_dump(fields, sort_keys=False))
    return path


def test_convert_original_builds_the_dataset(tmp_path, capsys, record_original):
    src, root = tmp_path / "demos", tmp_path / "converted"
    _write_original_demos(src, [0, 1, 2, 60], record_original)
    argv = [
        "convert-original",
        str(src),
        "--root",
        str(root),
        "--recipe",
        str(_mini_original_recipe(tmp_path)),
    ]
    assert main([*argv, "--repo-id", "me/original", "--quiet"]) == 0
    assert "me/original" in capsys.readouterr().out
    assert load_split(root) == {"train": [0, 1, 2], "heldout": [3]}
    assert [r.source_id for r in load_metadata(root).episodes] == [0, 1, 2, 60]


def test_convert_original_with_the_default_recipe_lists_missing_files(tmp_path, capsys, record_original):
    src = tmp_path / "demos"
    _write_original_demos(src, [0, 1], record_original)
    assert main(["convert-original", str(src), "--root", str(tmp_path / "out")]) == 2
    err = _one_line_error(capsys)
    assert "missing demo files 2.txt" in err and "(178 of" in err
    assert not (tmp_path / "out").exists()


def test_convert_original_reports_the_bad_line(tmp_path, capsys, record_original):
    src = tmp_path / "demos"
    _write_original_demos(src, [0, 1, 2, 60], record_original)
    with (src / "1.txt").open("a") as f:
        f.write("1 2 3\n")
    argv = ["convert-original", str(src), "--root", str(tmp_path / "out")]
    assert main([*argv, "--recipe", str(_mini_original_recipe(tmp_path)), "--quiet"]) == 2
    assert f"{src / '1.txt'}:" in _one_line_error(capsys)
    assert not (tmp_path / "out").exists()


def test_convert_original_needs_root(tmp_path, capsys):
    assert main(["convert-original", str(tmp_path)]) == 2
    assert "--root" in capsys.readouterr().err


def test_help_lists_the_sub_commands(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in ("build", "convert-original", "info"):
        assert name in out


def test_cogail_cli_dispatches_to_dataset(tmp_path, capsys):
    assert cli.main(["dataset", "build", TINY, "--root", str(tmp_path / "tiny"), "--quiet"]) == 0
    assert "cogail/fetch_quest_tiny" in capsys.readouterr().out
