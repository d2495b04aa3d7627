"""The handover's 3D dataset view: world poses rebuilt from per-agent states, read back from the .rrd."""

from __future__ import annotations

import json

import numpy as np
import pytest
from lerobot.utils.constants import ACTION, OBS_STATE

from cogail_lerobot.data.writer import COGAIL_META_PATH, open_dataset, write_dataset
from cogail_lerobot.envs.handover import FPS
from cogail_lerobot.envs.handover.state import ACTION_NAMES, AGENT_DIM, STATE_NAMES
from cogail_lerobot.envs.handover.task import HUMAN_GIVES, ROBOT_GIVES
from cogail_lerobot.experts.handover import demonstrate
from cogail_lerobot.viz import commands
from cogail_lerobot.viz.scene_handover import (
    arm_bases,
    handover_point,
    rotation_matrices,
    table_centre,
    world_poses,
)

STEPS = 30


@pytest.fixture(scope="module")
def episodes():
    """Two short scripted episodes, one per role and strategy pair."""
    return demonstrate([0, 3], [HUMAN_GIVES, ROBOT_GIVES], [5, 6], max_steps=STEPS)


@pytest.fixture
def handover_root(episodes, tmp_path, monkeypatch):
    monkeypatch.setenv("HF_LEROBOT_HOME", str(tmp_path / "hf_lerobot"))
    monkeypatch.setenv("HF_HOME", str(tmp_path / "hf"))
    root = tmp_path / "handover"
    write_dataset(
        episodes,
        root=root,
        repo_id="cogail/handover_test",
        fps=FPS,
        split={"train": [0], "heldout": [1]},
        state_names=STATE_NAMES,
        action_names=ACTION_NAMES,
        robot_type="cogail_handover",
        progress=False,
    )
    return root


def test_world_poses_match_the_simulation():
    from cogail_lerobot.envs.handover.env import HandoverEnv

    env = HandoverEnv()
    try:
        for role in (HUMAN_GIVES, ROBOT_GIVES):
            obs, _ = env.reset(seed=3, options={"role": role})
            obs, *_ = env.step(np.zeros(len(ACTION_NAMES), dtype=np.float32))
            task = env.sim
            data = task.sim.data
            positions, rotations = arm_bases()
            np.testing.assert_allclose(positions, [robot.base_pos for robot in task.robots], atol=1e-6)
            np.testing.assert_allclose(rotations, [robot.base_ori for robot in task.robots], atol=1e-6)
            poses = world_poses(obs["agent_pos"][None])
            np.testing.assert_allclose(poses["hand"][0], data.site_xpos[task.eef_site_ids], atol=1e-5)
            sites = data.site_xmat[task.eef_site_ids].reshape(2, 3, 3)
            np.testing.assert_allclose(poses["hand_rotation"][0], sites, atol=1e-4)
            handle = data.geom_xpos[task.hammer_handle_geom_id]
            np.testing.assert_allclose(poses["handle"][0], [handle, handle], atol=1e-5)
            top = data.site_xpos[task.table_top_id]
            np.testing.assert_allclose(table_centre(role)[:2], top[:2], atol=1e-6)
            assert table_centre(role)[2] < top[2]
    finally:
        env.close()


def test_rotation_matrices_turn_about_the_vector():
    turn = rotation_matrices(np.array([[0.0, 0.0, np.pi / 2]]))[0]
    np.testing.assert_allclose(turn @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(rotation_matrices(np.zeros((1, 3)))[0], np.eye(3))


def test_recording_draws_hands_hammer_table_and_handover_point(handover_root, read_rrd, tmp_path):
    out = tmp_path / "handover.rrd"
    code = commands.main(
        ["dataset", "--dataset.root", str(handover_root), "--episode", "0", "1", "--save", str(out)]
    )
    assert code == 0
    rec = read_rrd(out)
    data = open_dataset(handover_root).hf_dataset.with_format("numpy")[:]
    meta = json.loads((handover_root / COGAIL_META_PATH).read_text())["episodes"]
    positions, rotations = arm_bases()
    for index, (strategy, role) in enumerate(((0, HUMAN_GIVES), (3, ROBOT_GIVES))):
        p, rows = f"episode_{index}/scene", data["episode_index"] == index
        states = data[OBS_STATE][rows].astype(np.float64)
        times, human = rec.points(f"{p}/hands/human", "Transform3D:translation")
        np.testing.assert_array_equal(times, data["frame_index"][rows])
        np.testing.assert_allclose(human, positions[0] + states[:, 0:3] @ rotations[0].T, atol=1e-5)
        _, robot = rec.points(f"{p}/hands/robot", "Transform3D:translation")
        robot_hand = positions[1] + states[:, AGENT_DIM : AGENT_DIM + 3] @ rotations[1].T
        np.testing.assert_allclose(robot, robot_hand, atol=1e-5)
        _, hammer = rec.points(f"{p}/hammer", "Transform3D:translation")
        np.testing.assert_allclose(hammer, human + states[:, 6:9] @ rotations[0].T, atol=1e-5)
        _, fingers = rec.column(f"{p}/hands/human/fingers", "Boxes3D:centers")
        gaps = [abs(f[1][0] - f[0][0]) for f in fingers]
        np.testing.assert_allclose(gaps, states[:, 12] + 0.012, atol=1e-5)

        (table,) = rec.static(f"{p}/table", "Boxes3D:centers")
        assert np.sign(table[1]) == (1 if role == ROBOT_GIVES else -1)
        (point,) = rec.static(f"{p}/handover_point", "Points3D:positions")
        np.testing.assert_allclose(point, handover_point(strategy, role), atol=1e-6)
        # Low-left for the human (its left is -x) and high-right for the robot (its right is -x as well).
        np.testing.assert_allclose(point, [-0.15, 0.0, (0.95, 1.10)[index]], atol=1e-9)

        for column, name in enumerate(ACTION_NAMES):
            _, values = rec.scalars(f"episode_{index}/action/{name}")
            np.testing.assert_allclose(values, data[ACTION][rows][:, column], atol=1e-6)
        _, strategies = rec.scalars(f"episode_{index}/labels/strategy")
        assert set(strategies.tolist()) == {strategy}
        info = rec.static(f"episode_{index}/info", "TextDocument:text")[0]
        for key in ("strategy", "role", "success", "length"):
            assert f"| {key} | {meta[index][key]} |" in info
        assert ("3D", p) in rec.views
