"""Partner protocol: a BC human cloned from held-out demos only, the scripted human, both roles."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_STATE

from cogail_lerobot.data.expert import load_expert_data
from cogail_lerobot.data.metadata import load_metadata
from cogail_lerobot.data.writer import open_dataset
from cogail_lerobot.envs.simulators import FETCH_QUEST
from cogail_lerobot.evaluation import interactive, protocols
from cogail_lerobot.evaluation.codes import load_demo_frames
from cogail_lerobot.evaluation.interactive import FAILURE_CAUSES, play
from cogail_lerobot.evaluation.partners import BcHuman, check_unused_seeds, fit_bc_humans, partner_seeds
from cogail_lerobot.policies import CogailConfig
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy


def _heldout_by_strategy(root) -> dict[int, list[int]]:
    meta = load_metadata(root)
    by_strategy: dict[int, list[int]] = {}
    for e in meta.split["heldout"]:
        by_strategy.setdefault(meta.records[e].strategy, []).append(e)
    return by_strategy


def test_bc_human_holds_exactly_the_heldout_frames_of_its_strategy(scripted_root):
    dataset = open_dataset(scripted_root)
    by_strategy = _heldout_by_strategy(scripted_root)
    memories = fit_bc_humans(dataset, by_strategy, history=10)
    train = set(load_metadata(scripted_root).split["train"])
    for strategy, episodes in by_strategy.items():
        assert not train & set(memories[strategy].episodes)
        expected = load_expert_data(dataset, episodes, 10, with_labels=False)
        torch.testing.assert_close(memories[strategy].obs, expected.obs)
        torch.testing.assert_close(memories[strategy].human_actions, expected.actions[:, :2])


def test_bc_human_beside_a_robot_replaying_the_demo_plays_the_demo_back_and_wins(
    scripted_root, planned_robot
):
    # With the robot replaying a held-out demo's robot half, the game passes through that demo's states,
    # so the nearest held-out history is the demo's own frame and the clone plays the demo's moves.
    dataset = open_dataset(scripted_root)
    by_strategy = _heldout_by_strategy(scripted_root)
    memories = fit_bc_humans(dataset, by_strategy, history=10)
    strategies = np.array(sorted(by_strategy))
    demos = [d.actions for d in load_demo_frames(dataset, [by_strategy[s][0] for s in strategies])]
    lengths = np.array([len(d) for d in demos])
    plan = np.zeros((lengths.max(), len(demos), 2), np.float32)
    for e, demo in enumerate(demos):
        plan[: len(demo), e] = demo[:, 2:]
    human = BcHuman(memories, strategies, partner_seeds(0, len(strategies)), noise_std=0.0, max_steps=300)
    result = play(planned_robot(plan), human, len(strategies), record_codes=True)
    assert result.success.all()
    np.testing.assert_array_equal(result.lengths, lengths)
    for e, demo in enumerate(demos):  # ψ of the stand-in is the partner's action: the demo's, step by step
        np.testing.assert_allclose(result.codes[: len(demo), e], demo[:, :2], atol=1e-6)


def test_partner_seeds_must_avoid_the_datasets_seed_block(scripted_root):
    meta = load_metadata(scripted_root)
    check_unused_seeds(meta, partner_seeds(0, 40))
    with pytest.raises(ValueError, match="--partner_seed_base"):
        check_unused_seeds(meta, partner_seeds(0, 40, base=5))
    used = meta.episodes[0].source_id
    with pytest.raises(ValueError, match=str(used)):
        check_unused_seeds(meta, np.array([used]))


def test_partner_protocol_writes_results_for_every_partner_role_and_seed(
    scripted_root, make_checkpoint, tmp_path
):
    checkpoints = [make_checkpoint("a", seed=0), make_checkpoint("b", seed=1)]
    out = tmp_path / "eval"
    argv = ["partner", "--policy.path", *map(str, checkpoints), f"--dataset.root={scripted_root}"]
    argv += ["--seeds", "0", "1", "--episodes", "2", "--output_dir", str(out)]
    assert protocols.main(argv) == 0

    results = json.loads((out / "results.json").read_text())
    assert results["protocol"] == "partner" and results["seeds"]["eval"] == [0, 1]
    assert {"python", "lerobot", "torch", "numpy", "scikit-learn"} <= set(results["versions"])
    assert results["config"]["episodes"] == 2 and results["config"]["partners"] == ["bc", "scripted"]
    assert results["episodes_per_partner"] == 2 * 4 * 2  # episodes x strategies x evaluation seeds
    assert results["strategy_roles"] == {"0": 0, "1": 1, "2": 0, "3": 1}
    assert sorted(results["bc_human"]) == ["0", "1", "2", "3"]
    assert [p["path"] for p in results["policies"]] == [str(c) for c in checkpoints]
    for policy in results["policies"]:
        assert policy["selfplay"]["episodes"] == 16 and len(policy["selfplay"]["per_seed"]) == 2
        for kind in ("bc", "scripted"):
            partner = policy["partners"][kind]
            assert partner["all"]["episodes"] == 16
            assert {r: s["episodes"] for r, s in partner["role"].items()} == {"0": 8, "1": 8}
            assert {s: v["episodes"] for s, v in partner["strategy"].items()} == dict.fromkeys("0123", 4)
            assert sum(partner["all"]["failures"].values()) == 16 - partner["all"]["successes"]
            for shares in partner["played"].values():
                assert sum(shares.values()) == pytest.approx(1.0)
            assert set(partner["all"]["failures"]) <= set(FAILURE_CAUSES)
            assert policy["gap"][kind] == pytest.approx(
                policy["selfplay"]["success_rate"] - partner["all"]["success_rate"]
            )
        assert set(policy["separability"]) >= {"silhouette", "nmi", "knn_accuracy"}
        diversity = policy["diversity"]
        assert diversity["codes"] == 64 and sum(diversity["share"].values()) == pytest.approx(1.0)
        assert diversity["min_share"] == min(diversity["share"][s] for s in "0123")
        examples = policy["partners"]["scripted"]["examples"]
        failures = policy["partners"]["scripted"]["all"]["failures"]
        assert {cause: len(listed) for cause, listed in examples.items()} == {
            cause: min(count, 3) for cause, count in failures.items()
        }
        for listed in examples.values():
            assert all(f"--strategy {e['strategy']} --seed {e['noise_seed']}" in e["command"] for e in listed)
    over = results["over_training_seeds"]
    assert over["selfplay"]["seeds"] == 2 and set(over["bc"]["role"]) == {"0", "1"}
    assert "gap" in over["scripted"]
    report = (out / "report.md").read_text()
    assert "![partner success](partner_success.png)" in report and "scripted human" in report
    assert "| scripted human | " in report and "strategy 3" in report and "Diversity" in report
    assert (out / "partner_success.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not any(p.name.startswith(".partial") for p in out.iterdir())


def test_partner_protocol_names_the_fix_for_seeds_the_dataset_used(
    scripted_root, make_checkpoint, capsys, tmp_path
):
    argv = ["partner", f"--policy.path={make_checkpoint()}", f"--dataset.root={scripted_root}"]
    argv += ["--partner_seed_base", "0", "--output_dir", str(tmp_path / "eval")]
    assert protocols.main(argv) == 2
    assert "--partner_seed_base" in capsys.readouterr().err
    assert not (tmp_path / "eval" / "results.json").exists()


def test_eval_lists_every_protocol_and_rejects_unknown_ones(capsys):
    assert protocols.main(["--help"]) == 0
    listed = capsys.readouterr().out
    assert all(name in listed for name in ("replay", "partner", "strategy-switch"))
    assert protocols.main(["nope"]) == 2
    assert "unknown protocol 'nope'" in capsys.readouterr().err


def test_partner_protocol_seats_the_scripted_robot_as_the_reference(scripted_root, tmp_path):
    out = tmp_path / "eval"
    argv = ["partner", "--robot=scripted", f"--dataset.root={scripted_root}", "--episodes", "2"]
    assert protocols.main([*argv, "--partners", "scripted", "--output_dir", str(out)]) == 0
    results = json.loads((out / "results.json").read_text())
    (robot,) = results["policies"]
    assert (robot["path"], robot["type"]) == ("scripted", "scripted")
    assert "skipped" in robot["diversity"] and "skipped" in robot["separability"]
    # Its self-play is the scripted pair, and beside the scripted human it plays the partner's strategy.
    assert robot["selfplay"]["success_rate"] == 1.0
    played = robot["partners"]["scripted"]["played"]
    assert all(shares[strategy] == 1.0 for strategy, shares in played.items())


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--robot=scripted", "--policy.path=x"], "drop --policy.path"),
        ([], "--policy.path=CKPT (or --robot=scripted)"),
    ],
)
def test_partner_protocol_needs_either_checkpoints_or_the_scripted_robot(
    scripted_root, flags, message, capsys, tmp_path
):
    argv = ["partner", *flags, f"--dataset.root={scripted_root}", "--output_dir", str(tmp_path / "eval")]
    assert protocols.main(argv) == 2
    assert message in capsys.readouterr().err


def test_self_play_in_worker_processes_is_played_in_batches_of_the_cores(monkeypatch):
    # Fetch-Quest's simulator dressed as one with a worker process per episode (the handover's): the
    # batches must add up to the episodes played at once, diamonds and codes included.
    torch.manual_seed(0)
    config = CogailConfig(device="cpu", z_seed=3)
    config.input_features = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(FETCH_QUEST.state_dim,))}
    config.output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(FETCH_QUEST.action_dim,))}
    policy = CogailPolicy(config)
    per_worker = dataclasses.replace(FETCH_QUEST, workers_per_episode=True)
    opened, open_simulator = [], interactive.open_simulator

    def counting(env, env_cfg, num_envs, *args):
        opened.append(num_envs)
        return open_simulator(env, env_cfg, num_envs, *args)

    monkeypatch.setattr(interactive, "open_simulator", counting)
    monkeypatch.setattr("os.cpu_count", lambda: 2)
    codes = np.random.default_rng(0).uniform(-1, 1, (5, 2)).astype(np.float32)
    whole = play(policy, None, 5, codes, max_steps=40, record_codes=True)
    batched = play(policy, None, 5, codes, max_steps=40, record_codes=True, env=per_worker)
    assert opened == [5, 2, 2, 1]
    for name in ("success", "lengths", "failures", "robot_diamond", "human_diamond", "first_pick"):
        np.testing.assert_array_equal(getattr(batched, name), getattr(whole, name))
    np.testing.assert_allclose(batched.codes, whole.codes)
