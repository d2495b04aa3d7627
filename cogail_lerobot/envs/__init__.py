"""Environments: the batched 2D-Fetch-Quest game, the robosuite handover, and their gymnasium / LeRobot faces.

Importing this package registers the gymnasium ids ``cogail/FetchQuest-v0`` and ``cogail/Handover-v0``
and the LeRobot env configs ``cogail_fetch`` and ``cogail_handover``; all registrations are idempotent.
robosuite itself is imported only when a handover env is made.
"""

from cogail_lerobot.envs import configs  # noqa: F401  (registers the LeRobot env configs)
from cogail_lerobot.envs.fetch_quest.gym_env import register_gym_env
from cogail_lerobot.envs.handover import register_gym_env as register_handover_gym_env

register_gym_env()
register_handover_gym_env()
