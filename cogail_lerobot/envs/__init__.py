"""Environments: the batched 2D-Fetch-Quest game and its gymnasium / LeRobot faces.

Importing this package registers the gymnasium id ``cogail/FetchQuest-v0`` and the LeRobot env config
``cogail_fetch``; both registrations are idempotent.
"""

from cogail_lerobot.envs import configs  # noqa: F401  (registers the LeRobot env configs)
from cogail_lerobot.envs.fetch_quest.gym_env import register_gym_env

register_gym_env()
