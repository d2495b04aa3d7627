"""A built wheel runs what a checkout runs: presets, recipes and the shipped checkpoint travel with it.

The sdist is built from a copy of the checkout and the wheel from that sdist (as a release build does),
then installed without dependencies into a fresh venv that borrows the project venv's third-party
packages. Every command runs from a folder outside the checkout, so only the installed package is found.
"""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
import tarfile
from pathlib import Path

import pytest

from cogail_lerobot.resources import FOLDERS

REPO = Path(__file__).resolve().parents[1]
NOT_BUILT_FROM = (".git", ".venv", "outputs", "build", "dist", "*.egg-info", "__pycache__", "*_cache")

PROBE = """
import json, sys
import cogail_lerobot
from cogail_lerobot.demo import SHIPPED_CHECKPOINT
from cogail_lerobot.resources import FOLDERS, resource
from lerobot.policies.factory import get_policy_class

policy = get_policy_class("cogail_alpha1").from_pretrained(SHIPPED_CHECKPOINT)
print(json.dumps({
    "package": cogail_lerobot.__file__,
    "checkpoint": str(SHIPPED_CHECKPOINT),
    "policy": policy.config.type,
    "files": {f: sorted(str(p.relative_to(resource(f))) for p in resource(f).rglob("*") if p.is_file())
              for f in FOLDERS},
}))
"""


def shipped_files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())


def borrowed_site_paths() -> list[str]:
    """The project venv's package folders, plus the plain folders its ``.pth`` files add (rerun's), but
    not its own install's hooks: the checkout's cogail_lerobot must stay out of reach."""
    paths = []
    for folder in map(Path, site.getsitepackages()):
        paths.append(str(folder))
        for pth in sorted(folder.glob("*.pth")):
            if pth.name.startswith("__editable__"):
                continue
            for line in pth.read_text().splitlines():
                if line and not line.startswith(("#", "import")):
                    path = (folder / line).resolve()
                    if path.is_dir() and not path.is_relative_to(REPO):
                        paths.append(str(path))
    return paths


def run(command: list[str | Path], cwd: Path, env: dict[str, str], timeout: int = 600) -> str:
    result = subprocess.run(
        [str(c) for c in command], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )
    output = result.stdout + result.stderr
    assert result.returncode == 0, f"{' '.join(map(str, command))} failed:\n{output[-4000:]}"
    return result.stdout


@pytest.mark.slow
def test_wheel_installed_in_a_fresh_venv_builds_trains_and_finds_the_shipped_checkpoint(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")} | {
        "HF_HOME": str(tmp_path / "hf"),
        "HF_LEROBOT_HOME": str(tmp_path / "lerobot"),
        "HF_HUB_OFFLINE": "1",
        "SDL_VIDEODRIVER": "dummy",
        "PIP_NO_INDEX": "1",
        "PIP_DISABLE_PIP_VERSION_CHECK": "1",
    }
    source = tmp_path / "source"
    shutil.copytree(REPO, source, symlinks=True, ignore=shutil.ignore_patterns(*NOT_BUILT_FROM))
    dist = tmp_path / "dist"
    build_sdist = f"from setuptools import build_meta; print(build_meta.build_sdist({str(dist)!r}))"
    sdist = dist / run([sys.executable, "-c", build_sdist], cwd=source, env=env).splitlines()[-1]
    with tarfile.open(sdist) as archive:
        members = archive.getnames()
    assert any(name.endswith("cogail_lerobot/resources/policies/cogail_alpha1.yaml") for name in members)
    wheel_from_sdist = ["-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-w", dist, sdist]
    run([sys.executable, *wheel_from_sdist], cwd=tmp_path, env=env)
    (wheel,) = dist.glob("*.whl")

    venv = tmp_path / "venv"
    run([sys.executable, "-m", "venv", "--without-pip", venv], cwd=tmp_path, env=env)
    python, cogail = venv / "bin" / "python", venv / "bin" / "cogail"
    purelib = "import sysconfig; print(sysconfig.get_path('purelib'))"
    venv_site = Path(run([python, "-c", purelib], cwd=tmp_path, env=env).strip())
    (venv_site / "project_venv.pth").write_text("\n".join(borrowed_site_paths()) + "\n")
    run([python, "-m", "pip", "install", "--no-deps", wheel], cwd=tmp_path, env=env)

    probe = json.loads(run([python, "-c", PROBE], cwd=tmp_path, env=env).splitlines()[-1])
    assert Path(probe["package"]).is_relative_to(venv), probe["package"]
    assert Path(probe["checkpoint"]).is_relative_to(venv) and probe["policy"] == "cogail_alpha1"
    assert probe["files"] == {folder: shipped_files(REPO / folder) for folder in FOLDERS}
    assert "fig6" in run([cogail, "reproduce", "--help"], cwd=tmp_path, env=env)

    root = tmp_path / "data" / "fetch_quest_tiny"
    run([cogail, "dataset", "build", "fetch_quest_tiny", "--root", root, "--quiet"], cwd=tmp_path, env=env)
    assert (root / "meta" / "info.json").is_file()

    out = tmp_path / "train"
    train = [
        *("policy=cogail_alpha1", "env=fetch_quest", "budget=tiny", "dataset=fetch_quest_tiny"),
        f"dataset.root={root}",
        f"output_dir={out}",
        # One update of the tiny budget, checkpointed and evaluated once.
        *("total_env_steps=400", "save_freq=1", "env_eval_freq=1"),
    ]
    run([cogail, "train", *train], cwd=tmp_path, env=env)
    assert (out / "checkpoints" / "last" / "pretrained_model" / "model.safetensors").is_file()

    lerobot_out = tmp_path / "lerobot_train"
    lerobot_train = [
        "--policy.type=cogail_alpha1",
        "--dataset.repo_id=cogail/fetch_quest_tiny",
        f"--dataset.root={root}",
        "--env_eval_freq=0",
        "--policy.push_to_hub=false",
        "--policy.device=cpu",
        "--steps=2",
        "--save_freq=2",
        "--batch_size=8",
        "--num_workers=0",
        "--wandb.enable=false",
        f"--output_dir={lerobot_out}",
    ]
    # LeRobot finds the plugin from the installed distribution alone (no --discover_packages_path).
    run([python, "-m", "lerobot.scripts.lerobot_train", *lerobot_train], cwd=tmp_path, env=env)
    assert (lerobot_out / "checkpoints" / "000002" / "pretrained_model" / "model.safetensors").is_file()
