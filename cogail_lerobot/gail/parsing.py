"""Long-form ``cogail train`` flags to a validated ``GailTrainConfig``, through LeRobot's own parser.

Its own module so that library code (the role-switch recipe, benchmarks) can build a trainer config
without importing a command module. No ``from __future__ import annotations`` here: LeRobot's parser
reads the config class from the real annotation of the wrapped function.
"""

import sys
from collections.abc import Iterator
from contextlib import contextmanager

from cogail_lerobot.gail.config import GailTrainConfig


def parse_config(args: list[str]) -> GailTrainConfig:
    """A validated ``GailTrainConfig`` from long-form flags, parsed by LeRobot's own parser."""
    from lerobot.configs import parser

    import cogail_lerobot  # noqa: F401  (registers the policy and env types)

    @parser.wrap()
    def _parse(cfg: GailTrainConfig) -> GailTrainConfig:
        cfg.validate()
        return cfg

    # LeRobot's parser reads the config class from the real (unstringified) annotation above, and it and
    # validate() read the flags from sys.argv.
    with _argv(["cogail train", *args]):
        return _parse()


@contextmanager
def _argv(args: list[str]) -> Iterator[None]:
    saved = sys.argv
    sys.argv = args
    try:
        yield
    finally:
        sys.argv = saved
