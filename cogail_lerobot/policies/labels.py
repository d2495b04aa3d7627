"""Carry the dataset's label columns through LeRobot's processor pipelines as complementary data.

Every policy pipeline starts with LeRobot's ``batch_to_transition``, which keeps ``observation.*``,
``action``, ``next.*``, ``*_is_pad`` and a fixed tuple of index keys, and silently drops any other
column. A custom converter passed to one pipeline does not help: converters are not serialised, and
LeRobot rebuilds every pipeline loaded from a checkpoint (``make_pre_post_processors(...,
pretrained_path=...)``, lerobot-train's ``--resume``) with its default converter. So the label keys join
that converter's tuple once, when the package is imported; fresh and reloaded pipelines then both hand
the labels to ``policy.forward``, and no network reads them: only the losses that need them (alpha-1's
classifier) do.
"""

from __future__ import annotations

from lerobot.processor import converters

from cogail_lerobot.data.schema import LABEL_KEYS


def keep_labels_as_complementary_data() -> None:
    """Make LeRobot's batch converter keep ``strategy_label`` and ``role_label`` (idempotent)."""
    keys = getattr(converters, "_COMPLEMENTARY_KEYS", None)
    if not isinstance(keys, tuple):
        raise ImportError(
            "lerobot.processor.converters no longer lists its complementary keys in `_COMPLEMENTARY_KEYS`; "
            "cogail_lerobot needs the lerobot version pinned in its pyproject.toml (0.6.1) to carry the "
            f"label columns {LABEL_KEYS} to the policies."
        )
    converters._COMPLEMENTARY_KEYS = keys + tuple(key for key in LABEL_KEYS if key not in keys)
