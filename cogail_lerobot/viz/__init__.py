"""Rerun playback of the project's data: dataset episodes, policy rollouts and the strategy space.

``cogail viz`` (``commands.py``) drives three recorders — ``dataset.py``, ``rollout.py``, ``latent.py`` —
which draw each episode through a task's scene (``scenes.py``; the 2D-Fetch-Quest one is
``scene_fetch.py``), send a default layout (``blueprint.py``) with every recording, and write it where
``recording.py`` says (an .rrd file, a native viewer or the web viewer).
"""
