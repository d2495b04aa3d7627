import numpy as np
import pytest
from PIL import Image

from cogail_lerobot.envs.fetch_quest import render
from cogail_lerobot.envs.fetch_quest.layout import STATE_NAMES
from cogail_lerobot.envs.fetch_quest.render import (
    BACKGROUND_COLOR,
    CELL_PX,
    DIAMOND_COLOR,
    DOOR_COLORS,
    FLAG_COLOR,
    FRAME_SHAPE,
    HUMAN_COLOR,
    ROBOT_COLOR,
    WALL_COLOR,
    render_episode_png,
    render_state,
)
from cogail_lerobot.envs.fetch_quest.simulator import FetchQuestSim


def start_state() -> np.ndarray:
    return FetchQuestSim(num_envs=1).states()[0]


def with_values(state: np.ndarray, **values: float) -> np.ndarray:
    state = state.copy()
    for name, value in values.items():
        state[STATE_NAMES.index(name)] = value
    return state


def centre_pixel(frame: np.ndarray, col: float, row: float) -> tuple[int, ...]:
    """Colour at the centre of the 1x1 sprite whose top-left corner is at (col, row)."""
    y, x = round(row * CELL_PX) + CELL_PX // 2, round(col * CELL_PX) + CELL_PX // 2
    return tuple(int(v) for v in frame[y, x])


def test_frame_is_a_500_px_rgb_uint8_image():
    frame = render_state(start_state())
    assert frame.shape == FRAME_SHAPE == (500, 500, 3)
    assert frame.dtype == np.uint8
    assert frame.flags.writeable and frame.flags.c_contiguous


def test_renderer_never_opens_a_window():
    render_state(start_state())
    assert not render.pygame.display.get_init()


def test_static_cells_have_their_colours():
    frame = render_state(start_state())
    assert centre_pixel(frame, 0, 0) == WALL_COLOR
    assert centre_pixel(frame, 7, 3) == WALL_COLOR  # pocket wall beside door0
    assert centre_pixel(frame, 5, 4) == BACKGROUND_COLOR  # empty floor
    assert centre_pixel(frame, 4, 1) == DOOR_COLORS[0]  # button that opens door0
    assert centre_pixel(frame, 6, 8) == DOOR_COLORS[1]
    flag_pixel = (round(1.5 * CELL_PX) + 4, round(1.5 * CELL_PX) - 10)  # inside the pennant
    assert tuple(frame[flag_pixel[1], flag_pixel[0]]) == FLAG_COLOR


def test_closed_door_is_solid_and_open_door_is_an_outline():
    closed = render_state(with_values(start_state(), door0_open=0.0, door1_open=0.0))
    assert centre_pixel(closed, 8, 3) == DOOR_COLORS[0]
    assert centre_pixel(closed, 1, 6) == DOOR_COLORS[1]

    door0_open = render_state(with_values(start_state(), door0_open=1.0, door1_open=0.0))
    assert centre_pixel(door0_open, 8, 3) == BACKGROUND_COLOR
    assert tuple(door0_open[3 * CELL_PX + 25, 8 * CELL_PX + 3]) == DOOR_COLORS[0]  # left edge of outline
    assert centre_pixel(door0_open, 1, 6) == DOOR_COLORS[1]  # door1 flag is a separate entry

    door1_open = render_state(with_values(start_state(), door0_open=0.0, door1_open=1.0))
    assert centre_pixel(door1_open, 1, 6) == BACKGROUND_COLOR
    assert centre_pixel(door1_open, 8, 3) == DOOR_COLORS[0]


def test_agents_and_diamonds_are_drawn_where_the_state_puts_them():
    frame = render_state(start_state())
    assert centre_pixel(frame, 3, 2) == HUMAN_COLOR
    assert centre_pixel(frame, 5, 7) == ROBOT_COLOR
    assert centre_pixel(frame, 8, 2) == DIAMOND_COLOR  # D0
    assert centre_pixel(frame, 1, 7) == DIAMOND_COLOR  # D1
    assert HUMAN_COLOR != ROBOT_COLOR

    moved = with_values(start_state(), human_col=0.45, human_row=0.4, robot_col=0.62, robot_row=0.55)
    moved = with_values(moved, diamond1_col=0.25, diamond1_row=0.33)
    frame = render_state(moved)
    assert centre_pixel(frame, 4.5, 4.0) == HUMAN_COLOR
    assert centre_pixel(frame, 6.2, 5.5) == ROBOT_COLOR
    assert centre_pixel(frame, 2.5, 3.3) == DIAMOND_COLOR
    assert centre_pixel(frame, 3, 2) == BACKGROUND_COLOR  # nothing left behind at the start


def test_carried_diamond_shows_over_its_carrier():
    frame = render_state(with_values(start_state(), diamond0_col=0.3, diamond0_row=0.2))
    assert centre_pixel(frame, 3, 2) == DIAMOND_COLOR
    assert centre_pixel(frame, 3, 2.32) == HUMAN_COLOR  # the agent still shows around it


def test_repeated_frames_do_not_draw_into_the_cached_background():
    first = render_state(start_state())
    render_state(with_values(start_state(), human_col=0.5, human_row=0.5))
    assert np.array_equal(render_state(start_state()), first)


@pytest.mark.parametrize("shape", [(9,), (2, 10), ()])
def test_render_state_rejects_anything_but_one_frame(shape):
    with pytest.raises(ValueError, match="10"):
        render_state(np.zeros(shape, dtype=np.float32))


def test_render_state_rejects_non_finite_states():
    with pytest.raises(ValueError, match="finite"):
        render_state(with_values(start_state(), human_col=np.nan))


def episode_states() -> np.ndarray:
    """Human walks right along row 2, robot up along column 5, 0.5 cells per step."""
    sim = FetchQuestSim(num_envs=1)
    states = [sim.states()[0]]
    for _ in range(4):
        states.append(sim.step(np.array([[0.5, 0.0, 0.0, -0.5]], dtype=np.float32)).final_states[0])
    return np.stack(states)


def test_episode_png_shows_final_frame_and_both_trails(tmp_path):
    states = episode_states()
    path = render_episode_png(states, tmp_path / "plots" / "episode.png")
    assert path == tmp_path / "plots" / "episode.png"
    image = np.asarray(Image.open(path).convert("RGB"))
    assert image.shape == FRAME_SHAPE
    final_human, final_robot = states[-1, 0:2] * 10, states[-1, 2:4] * 10
    assert centre_pixel(image, *final_human) == HUMAN_COLOR
    assert centre_pixel(image, *final_robot) == ROBOT_COLOR
    # The start cells are left, so only the translucent trails are there: tinted, not floor.
    human_trail, robot_trail = np.array(centre_pixel(image, 3, 2)), np.array(centre_pixel(image, 5, 7))
    assert human_trail[2] > human_trail[0] > BACKGROUND_COLOR[0]  # bluish
    assert robot_trail[0] > robot_trail[2] > BACKGROUND_COLOR[2] - 1  # reddish
    assert [p.name for p in path.parent.iterdir()] == ["episode.png"]  # no temporary file left


def test_episode_png_rejects_other_formats_and_writes_nothing(tmp_path):
    with pytest.raises(ValueError, match=r"\.png"):
        render_episode_png(episode_states(), tmp_path / "episode.jpg")
    with pytest.raises(ValueError, match="T >= 1"):
        render_episode_png(np.zeros((0, 10)), tmp_path / "episode.png")
    assert list(tmp_path.iterdir()) == []
