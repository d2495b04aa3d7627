"""Evaluation protocols for trained checkpoints (``cogail eval``): replay of held-out demonstrations."""
