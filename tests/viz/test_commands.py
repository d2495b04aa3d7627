"""``cogail viz`` on the command line: dispatch, help, live-viewer flags (parsed, never opened), validity."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from cogail_lerobot import cli
from cogail_lerobot.viz import commands

REQUIRED = {
    "dataset": ["--dataset.root", "d"],
    "rollout": ["--policy.path", "p"],
    "latent": ["--policy.path", "p", "--dataset.root", "d"],
}


def test_cogail_dispatches_viz_and_its_help_lists_the_three_recordings(capsys):
    assert "viz" in cli.COMMANDS
    assert cli.main(["viz", "--help"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in REQUIRED)


@pytest.mark.parametrize("command", sorted(REQUIRED))
@pytest.mark.parametrize("flag", ["--serve", "--spawn"])
def test_live_viewer_flags_parse_and_exclude_a_file(command, flag):
    args = commands.build_parser().parse_args([command, *REQUIRED[command], flag, "--web-port", "9100"])
    assert getattr(args, flag.removeprefix("--")) and args.save is None and args.web_port == 9100
    assert commands.main([command, *REQUIRED[command], flag, "--save", "x.rrd"]) == 2


def test_dataset_needs_a_dataset_and_the_partner_must_be_known():
    assert commands.main(["dataset"]) == 2
    assert commands.main(["rollout", "--policy.path", "p", "--partner", "robot"]) == 2


def test_rerun_verifies_every_kind_of_recording(make_tiny_dataset, make_checkpoint, tmp_path):
    root = make_tiny_dataset(num_train=1, num_heldout=2)
    ckpt = make_checkpoint(history=3)
    files = [tmp_path / f"{name}.rrd" for name in ("dataset", "rollout", "latent")]
    dataset, rollout, latent = (["--save", str(path)] for path in files)
    assert commands.main(["dataset", "--dataset.root", str(root), "--split", "heldout", *dataset]) == 0
    assert commands.main(["rollout", "--policy.path", str(ckpt), "--episodes", "1", *rollout]) == 0
    assert commands.main(["latent", "--policy.path", str(ckpt), "--dataset.root", str(root), *latent]) == 0
    # The viewer's own check that every chunk decodes into the archetypes it claims to hold.
    rerun = Path(sys.executable).with_name("rerun")
    result = subprocess.run([str(rerun), "rrd", "verify", *map(str, files)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_rollout_png_draws_one_picture_per_episode_and_is_refused_on_the_handover(
    make_checkpoint, tmp_path, capsys
):
    ckpt = make_checkpoint(history=3)
    pictures = tmp_path / "pictures"
    argv = ["rollout", "--policy.path", str(ckpt), "--partner", "scripted", "--episodes", "2"]
    argv += ["--max_steps", "20", "--save", str(tmp_path / "r.rrd"), "--png", str(pictures)]
    assert commands.main(argv) == 0
    assert sorted(p.name for p in pictures.iterdir()) == ["rollout_0.png", "rollout_1.png"]
    assert (pictures / "rollout_0.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "drew rollout 1" in capsys.readouterr().out
    handover = ["rollout", "--policy.path", str(ckpt), "--env", "handover", "--png", str(pictures)]
    assert commands.main(handover) == 2
    assert "--png draws 2D-Fetch-Quest episodes; --env handover has no picture" in capsys.readouterr().err
