"""meta/cogail.json: one typed, read-only object, parsed in one place, with errors that name the file."""

from __future__ import annotations

import dataclasses
import json

import pytest

from cogail_lerobot.data.metadata import (
    COGAIL_META_PATH,
    DatasetMetadata,
    EpisodeRecord,
    MalformedMetadataError,
    load_metadata,
    load_split,
    write_metadata,
)

GOOD = {
    "repo_id": "someone/tiny",
    "cogail_split": {"train": [0, 2], "heldout": [1]},
    "episodes": [
        {
            "episode_index": i,
            "strategy": i % 4,
            "role": i % 2,
            "source_id": 100 + i,
            "success": i != 1,
            "length": 12,
        }
        for i in range(3)
    ],
    "provenance": {"recipe": {"name": "unit", "source": "scripted", "seed": 3}, "dropped": {"train": [0]}},
}


def _root_with(tmp_path, content) -> object:
    (tmp_path / "meta").mkdir(parents=True, exist_ok=True)
    text = content if isinstance(content, str) else json.dumps(content)
    (tmp_path / COGAIL_META_PATH).write_text(text)
    return tmp_path


def test_fields_are_typed_and_looked_up_by_episode(tmp_path):
    meta = load_metadata(_root_with(tmp_path, GOOD))
    assert meta.repo_id == "someone/tiny"
    assert meta.split == {"train": (0, 2), "heldout": (1,)}
    assert meta.records[1] == EpisodeRecord(1, strategy=1, role=1, source_id=101, success=False, length=12)
    assert meta.split_of == {0: "train", 2: "train", 1: "heldout"}
    assert meta.recipe == {"name": "unit", "source": "scripted", "seed": 3}
    assert load_split(tmp_path) == {"train": [0, 2], "heldout": [1]}


def test_it_is_read_only(tmp_path):
    meta = load_metadata(_root_with(tmp_path, GOOD))
    with pytest.raises(dataclasses.FrozenInstanceError):
        meta.repo_id = "other"
    with pytest.raises(TypeError):
        meta.split["train"] = (1,)
    with pytest.raises(dataclasses.FrozenInstanceError):
        meta.episodes[0].role = 1


def test_writing_gives_back_the_same_file(tmp_path):
    original = json.dumps(GOOD, indent=2) + "\n"
    meta = load_metadata(_root_with(tmp_path, original))
    out = tmp_path / "copy"
    (out / "meta").mkdir(parents=True)
    write_metadata(out, meta)
    assert (out / COGAIL_META_PATH).read_text() == original


def test_written_datasets_keep_the_format_byte_for_byte(tmp_path, make_tiny_dataset):
    root = make_tiny_dataset(num_train=2, num_heldout=1)
    text = (root / COGAIL_META_PATH).read_text()
    raw = json.loads(text)
    assert list(raw) == ["repo_id", "cogail_split", "episodes", "provenance"]
    assert list(raw["episodes"][0]) == ["episode_index", "strategy", "role", "source_id", "success", "length"]
    assert json.dumps(load_metadata(root).to_json(), indent=2) + "\n" == text


def test_records_and_provenance_may_be_absent(tmp_path):
    meta = load_metadata(_root_with(tmp_path, {"repo_id": "someone/plain", "cogail_split": {"train": [0]}}))
    assert meta.episodes == () and meta.records == {} and meta.provenance == {} and meta.recipe == {}


def _with(**changes) -> dict:
    return {**GOOD, **changes}


def _with_record(**changes) -> dict:
    return _with(episodes=[{**GOOD["episodes"][0], **changes}, *GOOD["episodes"][1:]])


@pytest.mark.parametrize(
    "content, problem",
    [
        pytest.param('{"repo_id": "someone/tiny",', "is not valid JSON", id="truncated"),
        pytest.param([1, 2], "holds a JSON list, not an object", id="not-an-object"),
        pytest.param({k: v for k, v in GOOD.items() if k != "repo_id"}, "`repo_id` is None", id="no-repo-id"),
        pytest.param(_with(cogail_split={"train": "0-2"}), "`cogail_split` must map", id="split-not-lists"),
        pytest.param(
            _with(cogail_split={"train": [0, 1, 2, 3]}), "names episodes [3]", id="split-unrecorded"
        ),
        pytest.param(_with(episodes={"0": {}}), "`episodes` must be a list", id="episodes-not-a-list"),
        pytest.param(_with(episodes=[1, 2, 3]), r"`episodes[0]` is not an object", id="record-not-an-object"),
        pytest.param(
            _with_record(role=None), r"`episodes[0].role` is None, not a JSON integer", id="no-role"
        ),
        pytest.param(
            _with_record(length=True), r"`episodes[0].length` is True, not a JSON integer", id="bool"
        ),
        pytest.param(
            _with_record(success=1), r"`episodes[0].success` is 1, not a JSON boolean", id="int-success"
        ),
        pytest.param(_with_record(episode_index=1), "an episode index more than once", id="duplicate"),
        pytest.param(_with(provenance=["recipe"]), "`provenance` must be an object", id="provenance"),
    ],
)
def test_a_malformed_file_is_named_with_its_problem_and_the_fix(tmp_path, content, problem):
    root = _root_with(tmp_path, content)
    with pytest.raises(MalformedMetadataError) as raised:
        load_metadata(root)
    message = str(raised.value)
    assert message.startswith(str(root / COGAIL_META_PATH))
    assert problem in message and "cogail dataset build" in message
    assert isinstance(raised.value, ValueError)  # the commands report ValueErrors as bad input


def test_a_missing_file_says_how_to_build_a_dataset(tmp_path):
    with pytest.raises(FileNotFoundError, match="cogail dataset build"):
        load_metadata(tmp_path)


def test_parsing_accepts_what_it_writes():
    meta = DatasetMetadata.from_json(GOOD)
    assert DatasetMetadata.from_json(meta.to_json()) == meta and meta.to_json() == GOOD
