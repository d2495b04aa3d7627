"""Environments: the batched 2D-Fetch-Quest game (and its gymnasium / LeRobot faces)."""
