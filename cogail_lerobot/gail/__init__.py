"""The adversarial trainer: BC warm start, self-play rollouts, discriminator reward, PPO + Co-GAIL losses.

``cogail train`` (``commands.py``) parses a ``GailTrainConfig`` (``config.py``) and runs ``trainer.train``;
the loop and its phases are in ``trainer.py``.
"""
