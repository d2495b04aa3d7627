"""Entry module LeRobot imports for the installed ``lerobot_policy_cogail`` distribution.

LeRobot's plugin discovery imports each ``lerobot_policy_*`` distribution by its own name; importing
the real package registers every policy and env config of this project.
"""

import cogail_lerobot  # noqa: F401
