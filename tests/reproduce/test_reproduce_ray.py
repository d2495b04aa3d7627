"""`cogail reproduce --backend ray`: runs as Ray Tune trials on a local 2-CPU Ray instance, skipped when
finished and resumed when killed, and clear errors when Ray is missing or the cluster unreachable."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml

from cogail_lerobot.ray_cluster import RayUnavailable, check_address
from cogail_lerobot.reproduce import commands
from cogail_lerobot.reproduce.recipes import load_experiment
from cogail_lerobot.reproduce.runs import LOG_FILE


def _recipe(tmp_path: Path, policy: str = "cogail_alpha1", **train) -> Path:
    """fig7's recipe cut down to one variant, alpha-1 by default, with extra ``cogail train`` settings."""
    raw = yaml.safe_load(Path(load_experiment("fig7").path).read_text())
    raw |= {"name": "one", "variants": [{"label": "alpha-1", "policy": policy, "train": train}]}
    path = tmp_path / "one.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def _argv(recipe: Path, out: Path) -> list[str]:
    return [str(recipe), "--budget", "tiny", "--seeds", "1", "--output_dir", str(out), "--backend", "ray"]


def _trainer_commands(run_dir: Path) -> list[str]:
    return [line for line in (run_dir / LOG_FILE).read_text().splitlines() if line.startswith("# ")]


def test_each_run_is_a_tune_trial_and_finished_runs_are_skipped(local_ray, tmp_path):
    recipe, out = _recipe(tmp_path), tmp_path / "out" / "one"
    assert commands.main(_argv(recipe, out)) == 0
    results = json.loads((out / "results.json").read_text())
    (run,) = results["runs"]
    assert run["status"] == "finished" and results["numbers"]["alpha-1"]["updates"] == [2, 3]
    assert (out / "figure.png").read_bytes()[:4] == b"\x89PNG" and (out / "report.md").is_file()
    from cogail_lerobot.reproduce.ray_tune import TUNE_DIR

    (experiment,) = (tmp_path / "out" / "runs" / TUNE_DIR).iterdir()  # Tune's record of the one trial
    assert [p.name for p in experiment.iterdir() if p.is_dir()] == ["cogail_alpha1_seed0"]
    trained = (Path(run["dir"]) / LOG_FILE).stat().st_mtime_ns

    assert commands.main(_argv(recipe, out)) == 0  # finished: no trial, nothing trained again
    assert (Path(run["dir"]) / LOG_FILE).stat().st_mtime_ns == trained
    assert len(list((tmp_path / "out" / "runs" / TUNE_DIR).iterdir())) == 1


def _trainers(output_dir: Path) -> list[int]:
    """The ``cogail train`` processes writing to ``output_dir`` (found by that argument)."""
    found = []
    for pid in (int(p) for p in os.listdir("/proc") if p.isdigit()):
        try:
            args = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if f"output_dir={output_dir}".encode() in args:
            found.append(pid)
    return found


def _wait_for(path: Path, timeout: float = 300) -> None:
    deadline = time.monotonic() + timeout
    while not path.is_dir() and time.monotonic() < deadline:
        time.sleep(0.05)


def _kill_trainer_after_first_checkpoint(checkpoint: Path, output_dir: Path, killed: list[int]) -> None:
    """Wait for the run's first checkpoint, then SIGKILL its trainer, as a node failure or the OOM killer
    would."""
    _wait_for(checkpoint)
    for pid in _trainers(output_dir):
        os.kill(pid, signal.SIGKILL)
        killed.append(pid)


def _run_dir(tmp_path: Path, settings: str) -> Path:
    return tmp_path / "out" / "runs" / "fetch_quest_tiny" / "tiny" / f"cogail_alpha1+{settings}" / "seed_0"


def test_a_trial_killed_mid_run_resumes_from_its_last_checkpoint(local_ray, tmp_path):
    # 10 updates, a checkpoint every 2: the kill lands between the first checkpoint and the end.
    recipe, out = _recipe(tmp_path, total_env_steps=4000), tmp_path / "out" / "one"
    run_dir = _run_dir(tmp_path, "total_env_steps=4000")
    killed: list[int] = []
    watcher = threading.Thread(
        target=_kill_trainer_after_first_checkpoint,
        args=(run_dir / "train" / "checkpoints" / "last" / "pretrained_model", run_dir / "train", killed),
    )
    watcher.start()
    try:
        assert commands.main(_argv(recipe, out)) == 0
    finally:
        watcher.join()
    assert len(killed) == 1
    first, second = _trainer_commands(run_dir)
    assert not first.endswith("resume=true") and second.endswith("resume=true")
    results = json.loads((out / "results.json").read_text())
    assert results["runs"][0]["status"] == "finished"
    assert results["numbers"]["alpha-1"]["updates"][-1] == 10  # trained to the end after the kill


def test_a_failing_trainer_is_reported_with_its_log_and_not_retried(local_ray, tmp_path, capsys):
    out = tmp_path / "out" / "one"
    assert commands.main(_argv(_recipe(tmp_path, policy="no_such_preset"), out)) == commands.EXIT_FAILED
    err = capsys.readouterr().err
    assert "1 of 1 runs failed" in err and "train.log" in err and not (out / "results.json").exists()
    (run_dir,) = (tmp_path / "out" / "runs" / "fetch_quest_tiny" / "tiny").iterdir()
    assert len(_trainer_commands(run_dir / "seed_0")) == 1  # an error is no kill: Tune does not retry it


def test_without_ray_the_backend_says_how_to_install_it(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now fails as if it were not installed
    out = tmp_path / "out" / "one"
    assert commands.main(_argv(_recipe(tmp_path), out)) == commands.EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "needs Ray, which is not installed" in err and "pip install 'lerobot_policy_cogail[ray]'" in err
    assert not out.exists()


@pytest.mark.parametrize("flag", [["--address", "10.0.0.1:6379"], ["--cpus_per_run", "2"]])
def test_ray_settings_without_the_ray_backend_are_refused(tmp_path, capsys, flag):
    argv = [str(_recipe(tmp_path)), "--budget", "tiny", *flag]
    assert commands.main(argv) == commands.EXIT_BAD_INPUT
    assert f"{flag[0]} is a setting of the Ray backend; pass it with --backend ray" in capsys.readouterr().err


def test_a_malformed_cluster_address_is_named_with_how_to_fix_it():
    pytest.importorskip("ray", reason="Ray is an optional extra: pip install -e '.[ray]'")
    # A fresh process: this one may already be in the module's local Ray instance, which is then used.
    code = "from cogail_lerobot.ray_cluster import connect; connect('head-node', 'cogail reproduce')"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode != 0
    assert "cogail reproduce: 'head-node' is not a Ray cluster address; give host:port" in done.stderr


def test_a_cluster_address_nothing_answers_at_fails_fast(monkeypatch):
    def refused(address, timeout):
        raise ConnectionRefusedError(111, "Connection refused")

    monkeypatch.setattr(socket, "create_connection", refused)
    with pytest.raises(RayUnavailable, match=r"at '10.0.0.9:6379' \(\[Errno 111\].*ray start --head"):
        check_address("10.0.0.9:6379", "cogail reproduce")


@pytest.mark.slow
def test_fig7_tiny_end_to_end_on_ray(local_ray, tmp_path):
    out = tmp_path / "fig7"
    assert commands.main(["fig7", "--budget", "tiny", "--output_dir", str(out), "--backend", "ray"]) == 0
    results = json.loads((out / "results.json").read_text())
    assert set(results["numbers"]) == {"Co-GAIL", "alpha-1", "reference"} and len(results["runs"]) == 4
    assert all(run["status"] == "finished" for run in results["runs"])
    for label in ("Co-GAIL", "alpha-1"):
        assert results["numbers"][label]["per_seed"].keys() == {"0", "1"}


@pytest.mark.slow
def test_an_interrupted_command_leaves_no_trainer_behind_and_resumes_when_run_again(tmp_path):
    pytest.importorskip("ray", reason="Ray is an optional extra: pip install -e '.[ray]'")
    # 200 updates: Ctrl-C lands mid-run. A process of its own, which starts its own local Ray instance.
    recipe, out = _recipe(tmp_path, total_env_steps=80_000), tmp_path / "out" / "one"
    run_dir = _run_dir(tmp_path, "total_env_steps=80000")
    command = [sys.executable, "-m", "cogail_lerobot.cli", "reproduce", *_argv(recipe, out)]
    driver = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _wait_for(run_dir / "train" / "checkpoints" / "last")
        driver.send_signal(signal.SIGINT)
        assert driver.wait(timeout=120) == commands.EXIT_INTERRUPTED
    finally:
        driver.kill()
    time.sleep(2)
    assert _trainers(run_dir / "train") == []  # the raylet reaped the trainer with its trial

    assert commands.main(_argv(recipe, out)) == 0
    assert _trainer_commands(run_dir)[-1].endswith("resume=true")
    assert json.loads((out / "results.json").read_text())["numbers"]["alpha-1"]["updates"][-1] == 200
