"""``cogail reproduce --backend ray``: every unfinished run a Ray Tune trial, on a local Ray instance or a
cluster.

A trial trains its run as the local pool does (``runs.Launcher``: a ``cogail`` subprocess writing into the
run's folder), so that folder stays the record of what finished, whichever backend ran it: finished runs
get no trial, and a trial whose trainer is killed (the process, or the node under it) is retried by Tune
and resumes from the run's last checkpoint (``resume=true``), as running the command again does. That is
also why no Tune checkpoints are kept and ``Tuner.restore`` is not needed: a new Tuner over the runs still
unfinished picks up where an interrupted one stopped.

On a cluster, the runs folder and the dataset must lie on a filesystem that every node mounts at the same
path (a trial on a node without it stops with an error saying so).
"""

from __future__ import annotations

import datetime as dt
import socket
from collections.abc import Sequence
from pathlib import Path

from ray import tune
from tqdm.auto import tqdm

from cogail_lerobot.ray_cluster import session
from cogail_lerobot.reproduce.runs import Launcher, Run, raise_if_failed, unfinished

FEATURE = "cogail reproduce --backend ray"
RETRIES = 2
"""Times Tune retries a trial whose trainer was killed, each retry resuming the run."""
TUNE_DIR = "ray_tune"
"""Tune's records of each ``--backend ray`` command (trial logs, experiment state), in the runs folder."""
EXIT_CODE = "exit_code"
"""The one metric a trial reports: how its trainer exited."""


class TrainerKilled(RuntimeError):
    """The run's trainer died from a signal; Tune retries the trial, which resumes the run."""


def train_trial(config: dict, runs: Sequence[Run]) -> None:
    """One Tune trial: train ``runs[config["run"]]`` from where its folder says it stopped."""
    run = runs[config["run"]]
    if not run.root.is_dir():
        raise FileNotFoundError(
            f"{run.root} does not exist on {socket.gethostname()}: the runs folder must be on a filesystem "
            "every Ray node shares, at the same path (pass such a --runs_dir)."
        )
    code = Launcher().train(run, run.state())
    if code < 0:
        raise TrainerKilled(f"The trainer of {run.root} was killed by signal {-code}.")
    tune.report({EXIT_CODE: code})


class _Progress(tune.Callback):
    """A progress bar over runs that moves as trials finish, and the runs that failed.

    The bar is made when the trials start: Tune pickles its callbacks with the Tuner, and a bar (with
    the terminal it writes to) does not pickle."""

    def __init__(self, runs: Sequence[Run], done: int, total: int) -> None:
        self.runs, self.done, self.total = runs, done, total
        self.bar: tqdm | None = None
        self.ended: set[int] = set()
        self.failed: list[Run] = []

    def setup(self, **info) -> None:
        self.bar = tqdm(total=self.total, initial=self.done, desc="training runs (ray)", unit="run")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()

    def on_trial_complete(self, iteration, trials, trial, **info) -> None:
        self._end(trial, failed=trial.last_result.get(EXIT_CODE) != 0)

    def on_trial_error(self, iteration, trials, trial, **info) -> None:
        # The trial itself failed (not its trainer, whose errors are in the run's train.log).
        tqdm.write(f"{_name(self.runs[trial.config['run']])}: trial failed, see {trial.error_file}")
        self._end(trial, failed=True)

    def on_trial_recover(self, iteration, trials, trial, **info) -> None:
        self.bar.write(
            f"{_name(self.runs[trial.config['run']])}: trainer killed, resuming its last checkpoint"
        )

    def _end(self, trial, failed: bool) -> None:
        index = trial.config["run"]
        self.ended.add(index)
        if failed:
            self.failed.append(self.runs[index])
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(failed=len(self.failed))


def run_trials(
    runs: Sequence[Run], tune_dir: Path, address: str | None, cpus_per_run: float, jobs: int | None
) -> None:
    """Train every run that has not finished as a Tune trial of ``cpus_per_run`` CPUs, at most ``jobs`` at
    once (``None``: as many as the cluster's CPUs hold); Tune's own records go to ``tune_dir``.

    ``address``: an existing cluster (``ray start``'s host:port, or "auto"); ``None`` starts a local
    instance for this call. Raises ``RunsFailed`` as ``runs.run_all`` does, and ``KeyboardInterrupt``
    when the trials were stopped before all of them ended.
    """
    if cpus_per_run <= 0:
        raise ValueError(f"--cpus_per_run must be positive, got {cpus_per_run}.")
    if jobs is not None and jobs < 1:
        raise ValueError(f"--jobs must be at least 1, got {jobs}.")
    todo = [run for run, _ in unfinished(runs)]
    if not todo:
        return
    for run in todo:  # a trial checks that it sees this folder: the runs folder is shared
        run.root.mkdir(parents=True, exist_ok=True)
    with session(address or "local", FEATURE):
        progress = _Progress(todo, len(runs) - len(todo), len(runs))
        tuner = tune.Tuner(
            tune.with_resources(tune.with_parameters(train_trial, runs=todo), {"cpu": cpus_per_run}),
            param_space={"run": tune.grid_search(list(range(len(todo))))},
            tune_config=tune.TuneConfig(
                max_concurrent_trials=jobs,
                trial_name_creator=lambda trial: _name(todo[trial.config["run"]]),
                trial_dirname_creator=lambda trial: _name(todo[trial.config["run"]]),
            ),
            run_config=tune.RunConfig(
                name=f"reproduce_{dt.datetime.now():%Y%m%d_%H%M%S}",
                storage_path=str(tune_dir),
                failure_config=tune.FailureConfig(max_failures=RETRIES),
                callbacks=[progress],
                verbose=0,
            ),
        )
        try:
            tuner.fit()
        finally:
            progress.close()
    if len(progress.ended) < len(todo):
        raise KeyboardInterrupt
    raise_if_failed(progress.failed, len(runs))


def _name(run: Run) -> str:
    return f"{run.variant.slug}_seed{run.seed}"
