"""Dataset features shared by every writer, loader and policy of the project.

Labels are stored as top-level columns ``strategy_label`` and ``role_label`` rather than under
``observation.*``: LeRobot builds a policy's input features from ``observation.*`` keys only, so a label
can never become a network input. LeRobot's default preprocessor drops such columns before
``policy.forward``; the project's policy processors carry them through as complementary data, so the
losses that need them (alpha-1's classifier, the role detector) receive them and nothing else does.
"""

from __future__ import annotations

from lerobot.utils.constants import ACTION, OBS_STATE

STRATEGY_LABEL = "strategy_label"
"""Per-frame int64 strategy label of the episode (0-based)."""
ROLE_LABEL = "role_label"
"""Per-frame int64 role label of the episode (Fetch-Quest: 0 = human fetches first, 1 = robot first)."""
LABEL_KEYS = (STRATEGY_LABEL, ROLE_LABEL)
SPLIT_INFO_KEY = "cogail_split"
"""Key in the dataset's ``meta/cogail.json`` holding {"train": [episode indices], "heldout": [...], ...}.

Not in ``meta/info.json``: LeRobot drops unknown keys there when loading and rewrites the file on every
save. Read it as ``cogail_lerobot.data.metadata.load_metadata(root).split``."""
DONE = "next.done"
SUCCESS = "next.success"


def dataset_features(state_names: list[str], action_names: list[str]) -> dict[str, dict]:
    """LeRobotDataset feature spec for a two-agent state-only task with strategy and role labels."""
    return {
        OBS_STATE: {"dtype": "float32", "shape": (len(state_names),), "names": list(state_names)},
        ACTION: {"dtype": "float32", "shape": (len(action_names),), "names": list(action_names)},
        STRATEGY_LABEL: {"dtype": "int64", "shape": (1,), "names": None},
        ROLE_LABEL: {"dtype": "int64", "shape": (1,), "names": None},
        DONE: {"dtype": "bool", "shape": (1,), "names": None},
        SUCCESS: {"dtype": "bool", "shape": (1,), "names": None},
    }
