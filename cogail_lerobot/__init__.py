"""Co-GAIL, alpha-1 and role-switching collaboration policies as a LeRobot plugin.

Importing the package registers the project's LeRobot env and policy configs and its gymnasium
environments; heavy modules load only when used.
"""

from cogail_lerobot import (
    envs,  # noqa: F401  (registers gymnasium ids and LeRobot env configs)
    policies,  # noqa: F401  (registers LeRobot policy configs)
)

__version__ = "0.1.0"
