"""Co-GAIL's co-policy with a DIAYN-style skill discriminator: MA-InfoGAIL's posterior on states only.

The reward bonus, the discriminator's loss on the rollouts and the trainer hooks are MA-InfoGAIL's; what
changes is what the discriminator reads (the state history, no action) and so how the robot infers the
code beside a partner: from the recent states, at every step, with nothing to remember between steps.
"""

from __future__ import annotations

from torch import Tensor

from cogail_lerobot.policies.cogail_diayn.configuration_cogail_diayn import CogailDiaynConfig
from cogail_lerobot.policies.ma_infogail.modeling_ma_infogail import MaInfoGailPolicy


class CogailDiaynPolicy(MaInfoGailPolicy):
    """The co-policy plus the skill discriminator ``policy.model.posterior`` (q(z | history)).

    ``select_action`` in "infer" mode returns the robot half of the mean for q's code of the current
    history; the partner's action is not read.
    """

    config_class = CogailDiaynConfig
    name = "cogail_diayn"

    def posterior_inputs(self, obs: Tensor, actions: Tensor | None) -> tuple[Tensor, ...]:
        """What q reads of a sample: the (B, K*S) history only."""
        return (obs,)

    def infer_codes(self, obs: Tensor, human: Tensor) -> Tensor:
        """q's codes of the histories; the human's action is not read."""
        return self.frame_codes(obs, None)

    def _inferred_z(self, batch: dict[str, Tensor], obs: Tensor) -> Tensor:
        return self.frame_codes(obs, None)

    def _remember_step(self, robot: Tensor) -> None:
        """Nothing to remember: the next step's code reads that step's history."""
