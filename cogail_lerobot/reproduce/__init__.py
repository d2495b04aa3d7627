"""The paper's experiments, one command each (``cogail reproduce <name>``), from the recipes in ``eval/``."""
