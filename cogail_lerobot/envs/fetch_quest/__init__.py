"""Co-GAIL's 2D-Fetch-Quest game: exact rules, batched simulator, renderer."""
