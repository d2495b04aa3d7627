"""`cogail push` sends a shipped checkpoint folder to the Hub file for file (the Hub itself is mocked)."""

from __future__ import annotations

import fnmatch
from pathlib import Path
from types import SimpleNamespace

import pytest

from cogail_lerobot.demo import SHIPPED_CHECKPOINT
from cogail_lerobot.hub import main, push_folder


class RecordingHub:
    """Stands in for ``HfApi``: records what would be created and which files would be sent."""

    def __init__(self):
        self.created, self.sent = [], {}

    def create_repo(self, repo_id, repo_type, private, exist_ok):
        self.created.append((repo_id, repo_type, private))
        return SimpleNamespace(repo_id=repo_id)

    def upload_folder(self, repo_id, repo_type, folder_path, allow_patterns, commit_message):
        for path in Path(folder_path).rglob("*"):
            if path.is_file() and any(fnmatch.fnmatch(path.name, p) for p in allow_patterns):
                self.sent[path.name] = path.read_bytes()
        return SimpleNamespace(commit_url=f"https://huggingface.co/{repo_id}/commit/0")


def test_the_shipped_checkpoint_is_sent_file_for_file_with_its_card():
    hub = RecordingHub()
    url = push_folder(SHIPPED_CHECKPOINT, "me/alpha1", api=hub)
    assert hub.created == [("me/alpha1", "model", False)] and url.endswith("/commit/0")
    on_disk = {p.name: p.read_bytes() for p in SHIPPED_CHECKPOINT.iterdir() if p.is_file()}
    assert hub.sent == on_disk  # every file, unchanged: weights, processors, configs, the model card
    assert b"library_name: lerobot" in hub.sent["README.md"]


def test_a_folder_without_a_card_is_refused_naming_what_is_missing(tmp_path, capsys):
    (tmp_path / "config.json").write_text("{}")
    with pytest.raises(FileNotFoundError, match="model.safetensors, README.md"):
        push_folder(tmp_path, "me/x", api=RecordingHub())
    assert main([str(tmp_path), "--repo-id", "me/x"]) == 2
    assert "README.md" in capsys.readouterr().err
