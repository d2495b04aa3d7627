"""``cogail record`` (two people make demonstrations) and ``cogail play`` (a person with a trained robot).

Both open the game window at the game's rate (Fetch-Quest's 10 fps; ``cogail play --env handover``: the
robosuite handover at 20 Hz, the person's arm on robosuite's keyboard). Kept episodes are saved when the
session ends, however it ends (Esc, the window closed, the episode count reached, Ctrl-C): the dataset
is rewritten beside the old one and swapped in, so an interruption never leaves it half-written.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from cogail_lerobot.humans.arm_keyboard import KEY_HELP
from cogail_lerobot.humans.controls import DEADZONE, DEFAULT_KEY_SPEED, HUMAN_KEYS, ROBOT_KEYS, ControlsError

if TYPE_CHECKING:
    from cogail_lerobot.humans.session import PlayedEpisode, Session
    from cogail_lerobot.humans.window import GameWindow

_INTERRUPTED = 130
GAMES = ("fetch_quest", "handover")


def _add_session_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--episodes", type=int, help="end the session after this many kept episodes")
    parser.add_argument(
        "--strategy",
        type=int,
        choices=range(4),
        help="play every episode with this strategy (Space starts it; Enter in the handover)",
    )
    parser.add_argument(
        "--input", default="keyboard", choices=("keyboard", "joystick"), help="keyboard or game controllers"
    )
    parser.add_argument(
        "--key_speed",
        type=float,
        default=DEFAULT_KEY_SPEED,
        help="cells per step a held key moves (a multiple of 0.1, at most 0.9; default %(default)s)",
    )
    parser.add_argument(
        "--axes", help="controller axis numbers, x,y per player (default: 0,1 and the second stick's)"
    )
    parser.add_argument("--deadzone", type=float, default=DEADZONE, help="stick deadzone (%(default)s)")
    parser.add_argument("--max_steps", type=int, default=300, help="episode step cap (default %(default)s)")
    parser.add_argument(
        "--fps", type=float, help="ticks per second (default: the game's rate; 0: as fast as it runs)"
    )
    parser.add_argument(
        "--screenshot_dir", type=Path, default=Path("."), help="where F12 saves screenshots (default: .)"
    )


def build_record_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cogail record",
        description=(
            "Two people play 2D-Fetch-Quest (human: WASD or the first stick, robot: the arrows or the second "
            "stick); won episodes are kept into a LeRobotDataset with strategy and role labels. Keys: 0-3 "
            "choose the strategy and start, Enter keeps, Backspace throws away, R redoes, Esc quits."
        ),
    )
    parser.add_argument("env", choices=("fetch_quest",), help="the game to record")
    parser.add_argument("--root", type=Path, required=True, help="dataset folder (appended to if it exists)")
    parser.add_argument("--repo_id", default="cogail/fetch_quest_recorded", help="repo id of a new dataset")
    parser.add_argument(
        "--heldout_every",
        type=int,
        default=3,
        help="of every N episodes of a strategy the last is held out (default %(default)s)",
    )
    parser.add_argument("--human_keys", default=HUMAN_KEYS, help="up,left,down,right (default %(default)s)")
    parser.add_argument("--robot_keys", default=ROBOT_KEYS, help="up,left,down,right (default %(default)s)")
    _add_session_flags(parser)
    return parser


def build_play_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cogail play",
        description=(
            "Play 2D-Fetch-Quest as the human (WASD or a stick) with a trained robot; the robot reads your "
            "moves (ψ's code z, or a role switch's detected role, on the panel). Keys: 0-3 choose the "
            "strategy you mean to play and start, Enter next episode (kept), Backspace throws away, R "
            "replays, Esc quits. With --env handover you drive the human arm (left) with robosuite's "
            f"keyboard ({KEY_HELP}); Enter starts a fixed strategy and q restarts."
        ),
    )
    parser.add_argument("--env", default="fetch_quest", choices=GAMES, help="the game (default %(default)s)")
    parser.add_argument(
        "--robot",
        default="policy",
        choices=("policy", "scripted"),
        help="who plays the robot: the checkpoint (default) or the scripted robot (handover)",
    )
    parser.add_argument("--policy.path", dest="policy_path", type=Path, help="checkpoint of the robot")
    parser.add_argument("--policy.device", dest="device", default="cpu", help="torch device (default: cpu)")
    parser.add_argument(
        "--role",
        type=int,
        choices=(0, 1),
        help="handover: who gives, 0 you or 1 the robot (default: drawn per episode)",
    )
    parser.add_argument("--seed", type=int, help="handover: seed of the first scene and the scripted robot")
    parser.add_argument("--keys", default=HUMAN_KEYS, help="your keys, up,left,down,right (%(default)s)")
    parser.add_argument("--save", type=Path, metavar="DIR", help="keep the sessions as a dataset here")
    parser.add_argument("--rrd", type=Path, metavar="FILE", help="write the sessions as a rerun recording")
    _add_session_flags(parser)
    return parser


def _session_config(args: argparse.Namespace, keep_failures: bool, need_role: bool, env: str = "fetch_quest"):
    from cogail_lerobot.envs.simulators import env_named
    from cogail_lerobot.humans.session import SessionConfig

    rate = env_named(env).fps
    return SessionConfig(
        episodes=args.episodes,
        strategy=args.strategy,
        max_steps=args.max_steps,
        fps=rate if args.fps is None else args.fps or None,
        keep_failures=keep_failures,
        need_role=need_role,
        screenshot_dir=args.screenshot_dir,
    )


def _controls(args: argparse.Namespace, players: int, key_maps: tuple[str, ...]):
    from cogail_lerobot.humans.controls import make_controls

    return make_controls(players, args.input, key_maps, args.key_speed, args.axes, args.deadzone)


def record(argv: list[str]) -> int:
    args = build_record_parser().parse_args(argv)
    from cogail_lerobot.humans.saving import check_destination, save_dataset
    from cogail_lerobot.humans.session import SecondPlayer

    try:
        check_destination(args.root)
        controls = _controls(args, 2, (args.human_keys, args.robot_keys))
        config = _session_config(args, keep_failures=False, need_role=True)
    except (ControlsError, ValueError) as error:
        print(f"cogail record: {error}", file=sys.stderr)
        return 2

    def save(kept) -> None:
        if not kept:
            print(f"no episode kept; {args.root} is unchanged")
            return
        when = time.strftime("%Y-%m-%dT%H:%M:%S")
        provenance = {"source": "recorded", "input": args.input, "time": when}
        indices = save_dataset(args.root, kept, args.heldout_every, provenance, args.repo_id)
        print(f"saved {len(indices)} episodes to {args.root} (episodes {indices[0]}..{indices[-1]})")

    from cogail_lerobot.humans.session import Session

    def session(window):
        return Session(window, controls, SecondPlayer(), config)

    return _run_session("cogail record", "2D-Fetch-Quest", session, save)


def play(argv: list[str]) -> int:
    args = build_play_parser().parse_args(argv)
    from cogail_lerobot.humans.saving import check_destination, save_dataset, save_recording

    try:
        _check_play_flags(args)
        if args.save is not None:
            check_destination(args.save, args.env)
        config = _session_config(args, keep_failures=True, need_role=args.save is not None, env=args.env)
        if args.env == "handover":
            from cogail_lerobot.humans.arm_keyboard import ArmKeyboard

            controls = ArmKeyboard()
        else:
            controls = _controls(args, 1, (args.keys,))
        robot = _robot(args)
    except (ControlsError, ValueError, FileNotFoundError) as error:
        print(f"cogail play: {error}", file=sys.stderr)
        return 2
    who = "scripted" if args.robot == "scripted" else str(args.policy_path)

    def save(kept) -> None:
        print(f"{len(kept)} episodes kept, {sum(e.success for e in kept)} won")
        if kept and args.save is not None:
            input_kind = "robosuite keyboard" if args.env == "handover" else args.input
            provenance = {"source": "play", "policy": who, "input": input_kind}
            if args.env == "handover":  # the session's arms ran the default controller
                from cogail_lerobot.envs.handover import DEFAULT_CONTROLLER

                provenance["controller"] = DEFAULT_CONTROLLER
            repo_id = f"cogail/{args.env}_play"
            indices = save_dataset(args.save, kept, 3, provenance, repo_id, env=args.env)
            print(f"saved {len(indices)} episodes to {args.save}")
        if kept and args.rrd is not None:
            path = save_recording(args.rrd, kept, {"policy": who, "partner": "a person"}, env=args.env)
            print(f"wrote {path} (open it with `rerun {args.rrd}`)")

    if args.env == "handover":
        from cogail_lerobot.humans.handover_session import BOARD_SIZE, HandoverSession, open_scene

        try:
            scene = open_scene(args.role, args.max_steps, args.seed)
        except RuntimeError as error:  # no OpenGL to draw the camera with; the message says what to set
            print(f"cogail play: {error}", file=sys.stderr)
            return 2

        def session(window):
            return HandoverSession(window, controls, robot, config, sim=scene)

        return _run_session("cogail play", f"you and {robot.title}", session, save, BOARD_SIZE)
    from cogail_lerobot.humans.session import Session

    return _run_session(
        "cogail play", f"you and {robot.title}", lambda w: Session(w, controls, robot, config), save
    )


def _check_play_flags(args: argparse.Namespace) -> None:
    if args.robot == "policy" and args.policy_path is None:
        raise ValueError("Name the robot's checkpoint: --policy.path=CKPT (or --robot scripted, handover).")
    if args.robot == "scripted" and args.env != "handover":
        raise ValueError(
            "--robot scripted plays the handover's scripted robot; with Fetch-Quest pass --policy.path=CKPT "
            "(e.g. pretrained/fetch_quest/cogail_alpha1)."
        )
    if args.env == "handover" and args.input != "keyboard":
        raise ValueError("The handover's arm is driven by robosuite's keyboard; leave out --input.")
    if args.env != "handover" and (args.role is not None or args.seed is not None):
        raise ValueError("--role and --seed set up handover scenes; Fetch-Quest has one level.")


def _robot(args: argparse.Namespace):
    """The robot's teammate: the scripted handover robot, or the checkpoint's policy."""
    if args.robot == "scripted":
        from cogail_lerobot.humans.scripted_robot import ScriptedHandoverRobot

        return ScriptedHandoverRobot(seed=0 if args.seed is None else args.seed)
    from cogail_lerobot.humans.policy_robot import PolicyRobot
    from cogail_lerobot.policies.loading import load_policy

    return PolicyRobot(load_policy(args.policy_path, args.device), str(args.policy_path), args.env)


def _run_session(
    command: str,
    title: str,
    make_session: Callable[[GameWindow], Session],
    save: Callable[[list[PlayedEpisode]], None],
    board_size: tuple[int, int] | None = None,
) -> int:
    """Open the window (of a ``board_size`` board; default Fetch-Quest's), make the session in it with
    ``make_session(window)``, run it and hand its kept episodes to ``save`` however it ends."""
    from cogail_lerobot.humans.window import BOARD_SIZE, GameWindow, NoDisplayError

    try:
        window = GameWindow(f"{command}: {title}", board_size or BOARD_SIZE)
    except NoDisplayError as error:
        print(f"{command}: {error}", file=sys.stderr)
        return 2
    session = None
    code = 0
    try:
        session = make_session(window)
        session.run()
    except KeyboardInterrupt:
        print("interrupted: saving the episodes kept so far", file=sys.stderr)
        code = _INTERRUPTED
    finally:
        window.close()
        if session is not None:
            session.close()
        save([] if session is None else session.kept)
    return code
