"""``cogail eval <protocol>``: the registry of evaluation protocols, and the dispatcher over it.

Each protocol module exposes ``main(argv) -> int`` and is imported only when asked for. A new protocol
is one more ``PROTOCOLS`` entry.
"""

from __future__ import annotations

import importlib
import sys
from dataclasses import dataclass


@dataclass(frozen=True)
class Protocol:
    module: str
    help: str
    argv_prefix: tuple[str, ...] = ()
    """Put back in front of the protocol's arguments: ``evaluation.commands`` parses the name itself."""


PROTOCOLS = {
    "replay": Protocol(
        "cogail_lerobot.evaluation.commands",
        "replay held-out demos: the human half open-loop, the robot from the policy",
        ("replay",),
    ),
    "partner": Protocol(
        "cogail_lerobot.evaluation.partner",
        "play with partners the robot never trained with (BC human, scripted human), both roles",
    ),
    "strategy-switch": Protocol(
        "cogail_lerobot.evaluation.strategy_switch",
        "the partner changes strategy mid-episode: does the robot follow?",
    ),
    "role-switch": Protocol(
        "cogail_lerobot.role_detection.protocol",
        "alpha-2: replay held-out demos against the role switch, the upper bound told the role, fixed roles",
    ),
}


def _usage() -> str:
    lines = ["usage: cogail eval <protocol> --policy.path=CKPT [options]", "", "protocols:"]
    lines += [f"  {name:<16} {protocol.help}" for name, protocol in PROTOCOLS.items()]
    lines += ["", "Run `cogail eval <protocol> --help` for a protocol's options."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0
    name, rest = argv[0], argv[1:]
    if name not in PROTOCOLS:
        print(f"cogail eval: unknown protocol {name!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    protocol = PROTOCOLS[name]
    return int(importlib.import_module(protocol.module).main([*protocol.argv_prefix, *rest]) or 0)
