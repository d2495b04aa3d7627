"""Shared test setup: an isolated, offline Hugging Face home and builders for tiny episodes and datasets."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from cogail_lerobot.data.episode import Episode
from cogail_lerobot.envs.fetch_quest.layout import ACTION_LIMIT, ACTION_NAMES, STATE_NAMES
from cogail_lerobot.envs.fetch_quest.simulator import FetchQuestSim

TASKS = ("fetch both diamonds and meet at opposite flags", "collaborate to carry the diamonds to the flags")
_HUB_ENV = ("HF_HOME", "HF_LEROBOT_HOME")


def pytest_configure(config: pytest.Config) -> None:
    # LeRobot and huggingface_hub read these once, when first imported: point them at a throwaway home
    # before any test module imports them, so nothing in the suite touches the user's cache or the Hub.
    home = Path(tempfile.mkdtemp(prefix="cogail-tests-hf-"))
    config._cogail_hf_home = home  # type: ignore[attr-defined]
    os.environ["HF_HOME"] = str(home / "hf")
    os.environ["HF_LEROBOT_HOME"] = str(home / "lerobot")
    os.environ["HF_HUB_OFFLINE"] = "1"
    os.environ["SDL_VIDEODRIVER"] = "dummy"


def pytest_unconfigure(config: pytest.Config) -> None:
    home = getattr(config, "_cogail_hf_home", None)
    if home is not None:
        shutil.rmtree(home, ignore_errors=True)


@pytest.fixture(autouse=True)
def isolated_hf_home(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Per-test HF_HOME / HF_LEROBOT_HOME for code that reads them at call time; offline, headless."""
    for name in _HUB_ENV:
        monkeypatch.setenv(name, str(tmp_path / "hf_home" / name.lower()))
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    return tmp_path / "hf_home"


def random_episodes(num: int, steps: int = 12, seed: int = 0) -> list[Episode]:
    """``num`` random-action Fetch-Quest episodes of ``steps + i % 3`` frames, labels cycling over i."""
    rng = np.random.default_rng(seed)
    lengths = steps + np.arange(num) % 3
    sim = FetchQuestSim(num)
    state = sim.reset()
    states = np.empty((lengths.max(), num, len(STATE_NAMES)), dtype=np.float32)
    actions = rng.uniform(-ACTION_LIMIT, ACTION_LIMIT, (lengths.max(), num, len(ACTION_NAMES)))
    actions = actions.astype(np.float32)
    for t in range(lengths.max()):
        states[t] = state
        state = sim.step(actions[t]).states
    return [
        Episode(
            states=states[: lengths[i], i].copy(),
            actions=actions[: lengths[i], i].copy(),
            success=i % 2 == 0,
            strategy=i % 4,
            role=(i // 2) % 2,
            task=TASKS[i % 2],
            source_id=100 + i,
        )
        for i in range(num)
    ]


@pytest.fixture
def make_episodes() -> Callable[..., list[Episode]]:
    """Builder of synthetic episodes: ``make_episodes(num, steps=12, seed=0)``."""
    return random_episodes


def original_recording(episode: Episode) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """An episode as Co-GAIL's recorder writes a demo file: every state (positions in cells) with the
    action that led to it, the first line with a zero action. Returns (T+1) states, actions and lines."""
    sim = FetchQuestSim(1)
    states = [sim.states()[0]]
    for action in episode.actions:
        states.append(sim.step(action[None]).final_states[0])
    states = np.stack(states)
    np.testing.assert_array_equal(states[:-1], episode.states)
    actions = np.concatenate([np.zeros((1, len(ACTION_NAMES)), np.float32), episode.actions])
    raw = states.astype(np.float64)
    raw[:, :8] = np.round(raw[:, :8] * 10, 1)
    lines = [" ".join(repr(float(v)) for v in [*s, *a]) for s, a in zip(raw, actions, strict=True)]
    return states, actions, lines


@pytest.fixture
def record_original() -> Callable[[Episode], tuple[np.ndarray, np.ndarray, list[str]]]:
    """``record_original(episode) -> (states, actions, lines)`` in Co-GAIL's demo-file format."""
    return original_recording


@pytest.fixture
def make_tiny_dataset(tmp_path: Path) -> Callable[..., Path]:
    """Builder of a tiny cogail LeRobotDataset on disk; returns its root.

    ``make_tiny_dataset(num_train=4, num_heldout=2, steps=12, repo_id="cogail/tiny", root=None)``:
    episodes 0..num_train-1 form the "train" split, the rest "heldout".
    """
    from cogail_lerobot.data.writer import write_dataset

    def build(
        num_train: int = 4,
        num_heldout: int = 2,
        steps: int = 12,
        repo_id: str = "cogail/tiny",
        root: Path | None = None,
    ) -> Path:
        root = tmp_path / "datasets" / repo_id if root is None else Path(root)
        total = num_train + num_heldout
        write_dataset(
            random_episodes(total, steps=steps),
            root=root,
            repo_id=repo_id,
            fps=10,
            split={"train": list(range(num_train)), "heldout": list(range(num_train, total))},
            state_names=STATE_NAMES,
            action_names=ACTION_NAMES,
            progress=False,
        )
        return root

    return build


@pytest.fixture(scope="session")
def handover_tiny_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The ``handover_tiny`` recipe's dataset (2 train, 2 held-out scripted demos, one per role), built
    once per session: robosuite demonstrations take tens of seconds."""
    from cogail_lerobot.data.recipes import build_dataset, load_recipe

    root = tmp_path_factory.mktemp("handover") / "handover_tiny"
    build_dataset(load_recipe("handover_tiny"), root=root, progress=False, workers=2)
    return root


@pytest.fixture
def lerobot_eval() -> Callable[..., dict]:
    """``lerobot_eval(checkpoint, out, *flags, env=None)``: see ``run_lerobot_eval``."""
    return run_lerobot_eval


def run_lerobot_eval(checkpoint: Path, out: Path, *flags: str, env: dict[str, str] | None = None) -> dict:
    """Run LeRobot's own `lerobot-eval` CLI on ``checkpoint`` (CPU, output in ``out``) with the env and
    eval ``flags``; returns the ``overall`` block of its ``eval_info.json``."""
    command = [
        str(Path(sys.executable).with_name("lerobot-eval")),
        f"--policy.path={checkpoint}",
        *flags,
        "--policy.device=cpu",
        f"--output_dir={out}",
    ]
    subprocess.run(command, check=True, env={**os.environ, **(env or {})}, timeout=600)
    return json.loads((out / "eval_info.json").read_text())["overall"]


@pytest.fixture(scope="module")
def local_ray():
    """A local Ray instance of 2 CPUs (what CI machines have) for one test module."""
    ray = pytest.importorskip("ray", reason="Ray is an optional extra: pip install -e '.[ray]'")
    ray.init(num_cpus=2, include_dashboard=False)
    yield ray
    ray.shutdown()
