from types import SimpleNamespace

import numpy as np
import pytest
import yaml
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import OBS_STATE

from cogail_lerobot.data import recipes
from cogail_lerobot.data.commands import main
from cogail_lerobot.data.episode import Episode
from cogail_lerobot.data.metadata import load_metadata
from cogail_lerobot.data.recipes import build_dataset, load_recipe, summarize
from cogail_lerobot.envs.handover.state import ACTION_DIM, STATE_DIM, STATE_NAMES
from cogail_lerobot.experts import handover
from cogail_lerobot.experts.handover import NUM_STRATEGIES, STRATEGIES, demonstrate

COLUMN = {name: i for i, name in enumerate(STATE_NAMES)}


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (([4], [0], [0]), r"Unknown handover strategies \[4\]; use labels 0-3 \(low_left"),
        (([-1], [0], [0]), r"Unknown handover strategies \[-1\]"),
        (([0], [2], [0]), "Unknown role 2"),
        (([0, 1], [0], [0, 1]), "2 strategies, 1 roles and 2 seeds"),
    ],
)
def test_bad_requests_are_clear_errors(args, message):
    with pytest.raises(ValueError, match=message):
        demonstrate(*args)


def test_max_steps_must_be_positive():
    with pytest.raises(ValueError, match="max_steps"):
        demonstrate([0], [0], [0], max_steps=0)


def test_episodes_carry_their_labels_and_repeat_from_their_seed():
    first, other = demonstrate([3, 3], [1, 1], [7, 8], max_steps=25)
    again = demonstrate([3], [1], [7], max_steps=25)[0]
    assert (first.strategy, first.role, first.source_id, len(first)) == (3, 1, 7, 25)
    assert first.states.shape == (25, STATE_DIM) and first.actions.shape == (25, ACTION_DIM)
    # Cut off long before the handover: a failed demonstration, and the demonstrator says why.
    assert not first.success and first.extra == {"failure": "timeout"}
    np.testing.assert_array_equal(first.states, again.states)
    np.testing.assert_array_equal(first.actions, again.actions)
    assert np.abs(first.actions - other.actions).max() > 0.05
    # In role 1 the robot gives: its arm moves toward the hammer, the human's waits.
    assert np.abs(first.actions[:, 7:10]).mean() > 2 * np.abs(first.actions[:, 0:3]).mean()


def test_default_recipe_follows_the_original_handover_data():
    recipe = load_recipe("handover")
    assert (recipe.source, recipe.fps, recipe.roles) == ("handover_scripted", 20, [0, 1])
    per_split = {split: len(recipe.roles) * sum(counts) for split, counts in recipe.episodes.items()}
    assert per_split == {"train": 150, "heldout": 66}


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"roles": []}, "roles must list distinct roles"),
        ({"roles": [0, 2]}, "roles must list distinct roles"),
        ({"roles": [1, 1]}, "roles must list distinct roles"),
        ({"roles": [0, 1], "episodes": {"train": [1, 1]}}, "must list 4 non-negative counts"),
        ({"roles": [0, 1], "fps": 10}, "fps must be 20"),
    ],
)
def test_bad_handover_recipes_are_named(tmp_path, fields, message):
    raw = {
        "name": "bad",
        "repo_id": "x/bad",
        "source": "handover_scripted",
        "fps": 20,
        "episodes": {"train": [1, 0, 0, 0]},
    }
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({**raw, **fields}))
    with pytest.raises(ValueError, match=message):
        load_recipe(path)


def test_roles_belong_to_handover_recipes_only(tmp_path):
    path = tmp_path / "fetch.yaml"
    fetch = {"name": "f", "repo_id": "x/f", "source": "scripted", "episodes": {"train": [1, 1, 1, 1]}}
    path.write_text(yaml.safe_dump({**fetch, "roles": [0, 1]}))
    with pytest.raises(ValueError, match="'roles' applies to handover_scripted recipes only"):
        load_recipe(path)


def _fake_episode(strategy: int, role: int, seed: int, success: bool) -> Episode:
    rng = np.random.default_rng(seed)
    return Episode(
        states=rng.normal(size=(6, STATE_DIM)).astype(np.float32),
        actions=rng.uniform(-1, 1, (6, ACTION_DIM)).astype(np.float32),
        success=success,
        strategy=strategy,
        role=role,
        task=handover.TASK,
        source_id=seed,
        extra={"failure": None if success else "dropped"},
    )


def test_recipe_plays_every_count_in_every_role_and_replaces_failures(tmp_path, monkeypatch):
    failing_seed = recipes.SEED_BLOCK + 1  # the second held-out seed of a seed-0 recipe
    calls = []

    def fake_demonstrate(
        strategies, roles, seeds, max_steps, workers, progress, controller, perturbation=None
    ):
        calls.append(len(seeds))
        controllers.add(controller)
        return [
            _fake_episode(s, r, seed, seed != failing_seed)
            for s, r, seed in zip(strategies, roles, seeds, strict=True)
        ]

    controllers = set()
    monkeypatch.setattr(handover, "demonstrate", fake_demonstrate)
    root = tmp_path / "tiny"
    dataset = build_dataset(load_recipe("handover_tiny"), root=root, progress=False)
    meta = load_metadata(root)
    records = meta.episodes
    assert [(r.role, r.strategy) for r in records] == [(0, 0), (1, 0), (0, 3), (1, 3)]
    assert meta.split == {"train": (0, 1), "heldout": (2, 3)}
    assert calls == [4, 1]
    assert meta.provenance["dropped"] == {"train": [[0] * 4, [0] * 4], "heldout": [[0] * 4, [0, 0, 0, 1]]}
    assert meta.provenance["failures"] == {"dropped": 1}
    assert controllers == {"osc_held"} and meta.provenance["recipe"]["controller"] == "osc_held"
    assert failing_seed not in {r.source_id for r in records}
    assert dataset.meta.features[OBS_STATE]["names"] == STATE_NAMES
    assert dataset.meta.robot_type == "cogail_handover_panda" and dataset.meta.fps == 20
    summary = summarize(root)
    assert "heldout 1" in summary and "by cause: dropped 1" in summary


@pytest.mark.slow
def test_every_strategy_hands_over_in_both_roles():
    jobs = [(s, r, seed) for s in range(NUM_STRATEGIES) for r in (0, 1) for seed in (21, 22)]
    episodes = demonstrate(*zip(*jobs, strict=True), workers=2)
    assert [e.extra["failure"] for e in episodes if not e.success] == []
    # Strategies are where the receiver takes the handle: its hand at the end, in the receiver's frame.
    for episode in episodes:
        receiver = "robot" if episode.role == 0 else "human"
        plan = STRATEGIES[episode.strategy]
        hand = episode.states[-1, [COLUMN[f"{receiver}_hand_{a}"] for a in "yz"]]
        assert np.sign(hand[0]) == -np.sign(plan.side)  # the giver's left is the receiver's right
        assert (hand[1] > 0.14) == (plan.height > 1.0)


@pytest.mark.slow
def test_cogail_dataset_build_handover_tiny(tmp_path, capsys):
    root = tmp_path / "handover_tiny"
    assert main(["build", "handover_tiny", "--root", str(root), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "cogail/handover_tiny" in out and "dropped and replaced by the next seed" in out
    dataset = LeRobotDataset("cogail/handover_tiny", root=root)
    assert dataset.num_episodes == 4
    frame = dataset[0]
    assert frame[OBS_STATE].shape == (STATE_DIM,) and frame["role_label"].item() == 0
    assert all(r.success for r in load_metadata(root).episodes)


# --- The scripted human arm alone, reacting to whatever drives the robot's -----------------------------


def _in_process_sim(seeds, roles):
    """An in-process HandoverVectorSim whose env e starts the scene of ``seeds[e]`` in ``roles[e]``."""
    from cogail_lerobot.envs.handover.vector import HandoverVectorSim

    sim = HandoverVectorSim(len(seeds), roles=list(roles), in_process=True)
    obs, _ = sim.envs.reset(seed=list(seeds))
    return sim, obs["agent_pos"]


def test_scripted_human_beside_the_scripted_robot_arm_is_the_demonstration():
    strategy, role, seed, steps = 2, 1, 11, 40
    (demo,) = demonstrate([strategy], [role], [seed], max_steps=steps)
    sim, first = _in_process_sim([seed], [role])
    try:
        np.testing.assert_array_equal(first[0], demo.states[0])
        human = handover.ScriptedHuman([strategy], [seed])
        style, noise = handover.episode_style(seed)
        robot = handover.ScriptedArm(sim.envs.envs[0].unwrapped.sim, 1, strategy, style, noise)
        for t in range(steps):
            action = np.concatenate([human.act(sim)[0], robot.act(t).astype(np.float32)])
            np.testing.assert_array_equal(action, demo.actions[t])
            sim.step(action[None])
    finally:
        sim.close()


def test_scripted_human_giver_lifts_the_hammer_and_waits_for_a_receiver_that_never_comes():
    sim, _ = _in_process_sim([4], [0])
    try:
        human = handover.ScriptedHuman([1], [4])
        for _ in range(110):
            result = sim.step(np.concatenate([human.act(sim), np.zeros((1, 7), np.float32)], axis=1))
        assert not result.done.any()
        state = result.states[0]
        assert state[COLUMN["human_grasp"]] == 1 and state[COLUMN["robot_grasp"]] == 0
        hand_z = state[COLUMN["human_hand_z"]]
        later = sim.step(np.concatenate([human.act(sim), np.zeros((1, 7), np.float32)], axis=1)).states[0]
        assert hand_z > 0.05 and abs(later[COLUMN["human_hand_z"]] - hand_z) < 0.01  # holding it up, still
    finally:
        sim.close()


def test_scripted_human_needs_the_simulations_in_process():
    with pytest.raises(ValueError, match="Unknown handover strategies \\[4\\]"):
        handover.ScriptedHuman([4], [0])
    with pytest.raises(ValueError, match="one seed per episode"):
        handover.ScriptedHuman([0, 1], [0])
    # What a worker-process simulator holds: an AsyncVectorEnv, with no envs at hand.
    workers = SimpleNamespace(envs=SimpleNamespace(num_envs=1), steps=np.zeros(1, np.int64), max_steps=300)
    with pytest.raises(ValueError, match="in_process=True"):
        handover.ScriptedHuman([0], [0]).act(workers)


def test_a_perturbed_demonstration_executes_pushes_but_records_the_clean_action(monkeypatch):
    executed = []
    step = handover.HandoverEnv.step

    def recording_step(self, action):
        executed.append(np.array(action, dtype=np.float32))
        return step(self, action)

    monkeypatch.setattr(handover.HandoverEnv, "step", recording_step)
    perturbation = handover.Perturbation(rate=0.3, scale=0.5, steps=3)
    (clean,) = demonstrate([0], [0], [5], max_steps=30)
    executed.clear()
    (pushed,) = demonstrate([0], [0], [5], max_steps=30, perturbation=perturbation)
    pushes = perturbation.pushes(5, 30)
    executed = np.stack(executed)
    # The env ran the scripted action plus the pushes; the episode holds the scripted action alone.
    np.testing.assert_allclose(executed, np.clip(pushed.actions + pushes, -1, 1), atol=1e-6)
    assert pushed.extra["perturbed_steps"] == int(pushes.any(axis=1).sum()) > 0
    assert not pushes[:, [3, 4, 5, 6, 10, 11, 12, 13]].any()  # rotation and gripper never pushed
    # Same scene and style: identical until the first push, then the hands are elsewhere.
    first = int(np.flatnonzero(pushes.any(axis=1))[0])
    np.testing.assert_array_equal(pushed.states[: first + 1], clean.states[: first + 1])
    assert np.abs(pushed.states[first + 2 :] - clean.states[first + 2 :]).max() > 1e-3


def test_recovery_recipe_perturbs_the_train_demonstrations_only(tmp_path, monkeypatch):
    recovery, default = load_recipe("handover_recovery"), load_recipe("handover")
    assert (recovery.episodes, recovery.seed, recovery.roles) == (
        default.episodes,
        default.seed,
        default.roles,
    )
    assert recovery.split_perturbation("train") == handover.Perturbation(rate=0.02, scale=0.5, steps=4)
    assert recovery.split_perturbation("heldout") is None and default.split_perturbation("train") is None
    large = load_recipe("handover_recovery_large")
    assert large.episodes["heldout"] == default.episodes["heldout"] and large.seed == default.seed
    assert sum(large.episodes["train"]) >= 2 * sum(default.episodes["train"])
    assert large.split_perturbation("train") == handover.Perturbation(rate=0.05, scale=0.5, steps=4)
    seen = []

    def fake_demonstrate(
        strategies, roles, seeds, max_steps, workers, progress, controller, perturbation=None
    ):
        seen.append((len(seeds), perturbation, controller))
        return [_fake_episode(s, r, seed, True) for s, r, seed in zip(strategies, roles, seeds, strict=True)]

    monkeypatch.setattr(handover, "demonstrate", fake_demonstrate)
    tiny = load_recipe("handover_tiny")
    tiny.perturbation = {"train": {"rate": 0.1, "scale": 0.2, "steps": 2}}
    build_dataset(tiny, root=tmp_path / "ds", progress=False)
    assert seen == [(2, handover.Perturbation(0.1, 0.2, 2), tiny.controller), (2, None, tiny.controller)]


@pytest.mark.parametrize(
    ("perturbation", "message"),
    [
        ({"test": {"rate": 0.1, "scale": 0.2, "steps": 2}}, r"splits \['test'\] that episodes does not"),
        ({"train": {"rate": 0.1, "scale": 0.2}}, r"perturbation.train must give exactly"),
        ({"train": {"rate": 2.0, "scale": 0.2, "steps": 2}}, r"perturbation.train: .*0 <= rate <= 1"),
    ],
)
def test_bad_perturbations_are_named(tmp_path, perturbation, message):
    fields = yaml.safe_load((recipes.RECIPES_DIR / "handover_tiny.yaml").read_text())
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(fields | {"perturbation": perturbation}))
    with pytest.raises(ValueError, match=message):
        load_recipe(path)
