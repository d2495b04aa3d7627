"""The folders that ship with the package: policy presets, dataset and experiment recipes, checkpoints.

They live at the top of the repository (``policies/``, ``datasets_cfg/``, ``eval/``, ``pretrained/``),
where users and docs find them. This package holds a relative symlink to each, so a checkout and an
editable install read the repository's own files (edits show at once, nothing to reinstall), while a
built wheel or sdist copies the files in place of the links (``package-data`` in pyproject.toml). Links
rather than a ``package-dir`` mapping: setuptools' editable finder maps only folders with an
``__init__.py`` listed by hand in ``packages``, and every existing editable install would need
reinstalling. Every lookup goes through ``resource`` so all kinds of install resolve the same way.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

FOLDERS = ("policies", "datasets_cfg", "eval", "pretrained")
"""The shipped folders, each a symlink here to the repository folder of the same name."""


def resource(folder: str, *parts: str) -> Path:
    """The shipped file or folder ``folder/parts...``, e.g. ``resource("pretrained", "fetch_quest",
    "cogail_alpha1")``; a path on disk, since callers glob folders and hand checkpoints to LeRobot."""
    name = "/".join((folder, *parts))
    if folder not in FOLDERS:
        raise FileNotFoundError(f"No shipped resource {name!r}: the package ships {', '.join(FOLDERS)}.")
    path = Path(os.fspath(resources.files(__name__).joinpath(folder, *parts))).resolve()
    if not path.exists():
        raise FileNotFoundError(
            f"No shipped resource {name!r} (looked at {path}). A checkout reaches {folder}/ through the "
            f"symlink cogail_lerobot/resources/{folder}; an installed package that lacks it was built "
            "without it: reinstall."
        )
    return path
