"""The training runs of an experiment: one ``cogail`` subprocess each, several at a time, resumable.

Every run lives in its own folder, named after what it trains, so experiments that need the same run
(Fig. 6 and Fig. 7 both train alpha-1 and Co-GAIL) share it:

    <runs_dir>/<dataset>/<budget + settings>/<policy + settings>/seed_<k>/
        run.json    the ``cogail train`` arguments and the run's status
        train.log   what the trainer printed
        train/      the trainer's output_dir (checkpoints, metrics.jsonl, learning curve)

A run whose ``run.json`` says it finished is skipped; a run that was killed after its first checkpoint
is resumed (``resume=true``); one killed before it starts over. A folder whose ``run.json`` holds other
arguments is refused rather than mixed into a figure it does not belong to.

A run is ``cogail train`` unless its variant's policy names another trainer (``TRAINERS``): alpha-2's
role detector alone (``cogail role-detector train``, long-form flags) or the whole role-switch recipe.
Those two write their model only when complete, so a killed one starts over instead of resuming.

``run_all`` trains the runs in a local process pool; ``reproduce.ray_tune`` makes each a Ray Tune trial
instead. Both take the runs still to train from ``unfinished`` and launch each with ``Launcher.train``.
"""

from __future__ import annotations

import datetime as dt
import json
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from lerobot.utils.constants import CHECKPOINTS_DIR, LAST_CHECKPOINT_LINK, PRETRAINED_MODEL_DIR
from tqdm.auto import tqdm

from cogail_lerobot.reproduce.recipes import Budget, Experiment, Variant

RUN_FILE = "run.json"
LOG_FILE = "train.log"
TRAIN_DIR = "train"
FINISHED, RESUMABLE, NEW = "finished", "resumable", "new"
EXIT_INTERRUPTED = 130


@dataclass(frozen=True)
class Trainer:
    """How one kind of run is launched and where it leaves its model."""

    command: tuple[str, ...]
    """The ``cogail`` sub-command."""
    checkpoint: str
    """The model's ``pretrained_model`` folder, relative to the run's output_dir."""
    resumable: bool = False
    long_flags: bool = False
    """Arguments as ``--key=value`` with no presets (``cogail role-detector train``), not the short form."""


GAIL = Trainer(("train",), f"{CHECKPOINTS_DIR}/{LAST_CHECKPOINT_LINK}/{PRETRAINED_MODEL_DIR}", resumable=True)
TRAINERS = {
    "cogail_role_detector": Trainer(("role-detector", "train"), PRETRAINED_MODEL_DIR, long_flags=True),
    "cogail_role_switch": Trainer(("train",), PRETRAINED_MODEL_DIR),
}
"""Variant policies not trained by a single ``cogail train`` GAIL run; any other policy is ``GAIL``."""


class RunsFailed(RuntimeError):
    """Some runs exited with an error; the others finished and are kept."""


@dataclass(frozen=True)
class Run:
    """One training run of one variant and seed."""

    variant: Variant
    seed: int
    root: Path
    args: tuple[str, ...]
    """Arguments of the trainer's command."""
    budget: Budget
    """The experiment budget the run belongs to (its evaluation settings too)."""

    @property
    def trainer(self) -> Trainer:
        return TRAINERS.get(self.variant.policy, GAIL)

    @property
    def output_dir(self) -> Path:
        return self.root / TRAIN_DIR

    @property
    def checkpoint(self) -> Path:
        """The ``pretrained_model`` folder of the run's (last) model."""
        return self.output_dir / self.trainer.checkpoint

    @property
    def metrics(self) -> Path:
        from cogail_lerobot.gail.curves import METRICS_FILE

        return self.output_dir / METRICS_FILE

    def state(self) -> str:
        """``FINISHED``, ``RESUMABLE`` (killed after a checkpoint) or ``NEW``."""
        record = self.root / RUN_FILE
        if not record.is_file():
            if self.root.exists() and any(self.root.iterdir()):
                raise ValueError(
                    f"{self.root} holds files but no {RUN_FILE}, so it is not a run this command made; "
                    "move it away or pass another --runs_dir."
                )
            return NEW
        info = json.loads(record.read_text())
        if info.get("args") != list(self.args):
            raise ValueError(
                f"{self.root} holds a run made with other arguments ({' '.join(info.get('args', []))}), not "
                f"{' '.join(self.args)}; delete that folder or pass another --runs_dir."
            )
        if info.get("status") == FINISHED and self.checkpoint.is_dir():
            return FINISHED
        return RESUMABLE if self.trainer.resumable and self.checkpoint.is_dir() else NEW

    def command(self, state: str) -> list[str]:
        resume = ["resume=true"] if state == RESUMABLE else []
        return [sys.executable, "-m", "cogail_lerobot.cli", *self.trainer.command, *self.args, *resume]

    def describe(self) -> dict:
        info = json.loads((self.root / RUN_FILE).read_text()) if (self.root / RUN_FILE).is_file() else {}
        return {
            "variant": self.variant.label,
            "seed": self.seed,
            "dir": str(self.root),
            "command": " ".join(["cogail", *self.trainer.command, *self.args]),
            "status": info.get("status"),
            "seconds": info.get("seconds"),
        }


def plan_runs(
    experiment: Experiment,
    budget: Budget,
    seeds: int,
    runs_dir: Path,
    dataset_root: Path,
    repo_id: str,
) -> list[Run]:
    """Every (variant, seed) run of ``experiment`` at ``budget``."""
    base = runs_dir / budget.dataset / budget.slug
    runs = []
    for variant in experiment.variants:
        for seed in range(seeds):
            root = base / variant.slug / f"seed_{seed}"
            settings = {**budget.train, **variant.train}
            if TRAINERS.get(variant.policy, GAIL).long_flags:
                # The detector trains on the whole dataset's train split; epochs etc. come in `settings`.
                args = (
                    f"--dataset.root={dataset_root}",
                    f"--seed={seed}",
                    f"--output_dir={root / TRAIN_DIR}",
                )
                args += tuple(f"--{key}={value}" for key, value in settings.items())
            else:
                args = (
                    f"policy={variant.policy}",
                    f"env={experiment.env}",
                    f"budget={budget.budget}",
                    f"dataset={budget.dataset}",
                    f"dataset.root={dataset_root}",
                    f"dataset.repo_id={repo_id}",
                    f"seed={seed}",
                    f"output_dir={root / TRAIN_DIR}",
                    *(f"{key}={value}" for key, value in settings.items()),
                )
            runs.append(Run(variant, seed, root.resolve(), args, budget))
    return runs


class Launcher:
    """Runs ``cogail train`` subprocesses and remembers them, so an interrupt can stop exactly those."""

    def __init__(self) -> None:
        self._procs: dict[int, subprocess.Popen] = {}
        self._lock = threading.Lock()
        self._stopped = False

    def train(self, run: Run, state: str) -> int:
        if state == NEW and run.output_dir.exists():
            shutil.rmtree(run.output_dir)  # killed before its first checkpoint: nothing to keep
        run.root.mkdir(parents=True, exist_ok=True)
        started = time.perf_counter()
        _write_record(run, "running", None)
        with (run.root / LOG_FILE).open("a") as log:
            log.write(f"\n# {dt.datetime.now():%Y-%m-%d %H:%M:%S} {' '.join(run.command(state))}\n")
            log.flush()
            with self._lock:
                if self._stopped:
                    return EXIT_INTERRUPTED
                proc = subprocess.Popen(run.command(state), stdout=log, stderr=subprocess.STDOUT)
                self._procs[proc.pid] = proc
            code = proc.wait()
            with self._lock:
                self._procs.pop(proc.pid, None)
        _write_record(run, FINISHED if code == 0 else f"failed (exit {code})", time.perf_counter() - started)
        return code

    def stop_all(self) -> None:
        """Start nothing more and terminate the runs in flight (only the processes started here)."""
        with self._lock:
            self._stopped = True
            procs = list(self._procs.values())
        for proc in procs:
            proc.terminate()
        for proc in procs:
            proc.wait()


def run_all(runs: Sequence[Run], jobs: int) -> None:
    """Train every run that has not finished, ``jobs`` at a time, with a progress bar over runs.

    Raises ``RunsFailed`` naming the logs of the runs that failed, after the others are done.
    """
    if jobs < 1:
        raise ValueError(f"--jobs must be at least 1, got {jobs}.")
    todo = unfinished(runs)
    progress = tqdm(total=len(runs), initial=len(runs) - len(todo), desc="training runs", unit="run")
    launcher, failed = Launcher(), []
    pool = ThreadPoolExecutor(max_workers=jobs)
    try:
        futures = {pool.submit(launcher.train, run, state): run for run, state in todo}
        for future in as_completed(futures):
            run = futures[future]
            if future.result() != 0:
                failed.append(run)
            progress.update(1)
            progress.set_postfix(failed=len(failed))
    except KeyboardInterrupt:
        # Before the pool waits for its threads: they wait on the subprocesses.
        pool.shutdown(wait=False, cancel_futures=True)
        launcher.stop_all()
        raise
    finally:
        pool.shutdown(wait=True)
        progress.close()
    raise_if_failed(failed, len(runs))


def unfinished(runs: Sequence[Run]) -> list[tuple[Run, str]]:
    """The runs still to train, each with its state (``RESUMABLE`` or ``NEW``): finished ones are skipped."""
    states = [(run, run.state()) for run in runs]
    return [(run, state) for run, state in states if state != FINISHED]


def raise_if_failed(failed: Sequence[Run], total: int) -> None:
    """``RunsFailed`` naming the logs of the ``failed`` runs (of ``total``), if there are any."""
    if failed:
        logs = "\n  ".join(str(run.root / LOG_FILE) for run in failed)
        raise RunsFailed(
            f"{len(failed)} of {total} runs failed; see\n  {logs}\nRun the same command again to retry "
            "them (finished runs are kept)."
        )


def _write_record(run: Run, status: str, seconds: float | None) -> None:
    record = {"args": list(run.args), "status": status, "seconds": seconds}
    partial = run.root / f"{RUN_FILE}.partial"
    partial.write_text(json.dumps(record, indent=2) + "\n")
    partial.replace(run.root / RUN_FILE)
