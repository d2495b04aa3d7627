"""``cogail push CKPT --repo-id USER/NAME``: share a checkpoint folder on the Hugging Face Hub as it is.

LeRobot's ``PreTrainedPolicy.push_model_to_hub`` re-saves the policy and writes a generic model card
from a training config; a shipped folder (``pretrained/<env>/<type>/``) already has its weights,
processors, train config and its own card with measured results, so it is uploaded file for file with
``HfApi.upload_folder``, in one commit, the card included.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

UPLOADED = ["*.safetensors", "*.json", "*.md"]
"""What a checkpoint folder holds that belongs on the Hub (LeRobot's own push sends the same kinds)."""
REQUIRED = ("config.json", "model.safetensors", "README.md")


def push_folder(folder: Path, repo_id: str, private: bool = False, api=None) -> str:
    """Upload ``folder`` to the model repo ``repo_id`` (created if missing); returns the commit URL."""
    folder = Path(folder)
    missing = [name for name in REQUIRED if not (folder / name).is_file()]
    if missing:
        raise FileNotFoundError(
            f"{folder} is not a checkpoint folder ready to share: it has no {', '.join(missing)}. Pass a "
            "pretrained_model folder with a model card (README.md), e.g. "
            "pretrained/fetch_quest/cogail_alpha1."
        )
    if api is None:
        from huggingface_hub import HfApi

        api = HfApi()
    repo = api.create_repo(repo_id=repo_id, repo_type="model", private=private, exist_ok=True)
    info = api.upload_folder(
        repo_id=repo.repo_id,
        repo_type="model",
        folder_path=folder,
        allow_patterns=UPLOADED,
        commit_message=f"Upload {folder.name}: weights, processors, configs and model card",
    )
    return str(getattr(info, "commit_url", info))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="cogail push", description=__doc__)
    parser.add_argument(
        "folder", type=Path, help="checkpoint folder (config.json, model.safetensors, README.md)"
    )
    parser.add_argument("--repo-id", required=True, help="Hub model repo, USER/NAME")
    parser.add_argument("--private", action="store_true", help="create the repo private")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        url = push_folder(args.folder, args.repo_id, args.private)
    except FileNotFoundError as error:
        print(f"cogail push: error: {error}", file=sys.stderr)
        return 2
    print(f"Pushed {args.folder} to {args.repo_id}: {url}")
    return 0
