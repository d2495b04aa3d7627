"""Configuration of alpha-1: Co-GAIL plus a strategy classifier on ψ's codes (the paper's §III-C)."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from cogail_lerobot.policies.cogail.configuration_cogail import CogailConfig

CLASSIFIERS = ("mlp", "anchors")


@PreTrainedConfig.register_subclass("cogail_alpha1")
@dataclass
class CogailAlpha1Config(CogailConfig):
    """Configuration class for alpha-1, which adds a strategy classifier φ to Co-GAIL.

    φ reads the strategy code ψ infers for an expert history and predicts the demonstration's strategy
    label; its cross-entropy shapes ψ so that different strategies get separable codes. Every other field
    is Co-GAIL's (see ``CogailConfig``).

    Args:
        n_strategies: Number of strategy labels in the dataset (0 .. n_strategies-1).
        classifier: What φ is. "mlp": the paper's network, latent_dim -> h -> h -> n_strategies (ReLU);
            it draws its own boundaries, so a strategy may end up owning a sliver of z-space. "anchors":
            no weights; strategy k's logit is -‖z - c_k‖² / ``anchor_temperature`` for fixed anchors c_k
            spread evenly on a circle in z's first two dimensions (``strategy_anchors``), so each
            strategy's codes gather around its own anchor and z-space is shared evenly.
        classifier_hidden: Width of φ's two hidden ReLU layers (latent_dim -> h -> h -> n_strategies).
        anchor_temperature: Temperature of the "anchors" classifier's logits: smaller pulls codes closer
            to their anchor before the loss lets go.
        lambda_classifier: λ3, weight of the classifier loss; 0 gives back Co-GAIL, and negative values
            (pushing strategies together, as the paper's sweep does) are allowed.
    """

    n_strategies: int = 4
    classifier: str = "mlp"
    classifier_hidden: int = 8
    anchor_temperature: float = 0.1
    lambda_classifier: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.latent_dim < 1:
            raise ValueError(
                f"alpha-1's classifier reads the strategy code, so `latent_dim` must be >= 1, got "
                f"{self.latent_dim}."
            )
        if self.n_strategies < 2:
            raise ValueError(f"`n_strategies` must be at least 2, got {self.n_strategies}.")
        if self.classifier not in CLASSIFIERS:
            raise ValueError(f"`classifier` must be one of {CLASSIFIERS}, got {self.classifier!r}.")
        if self.classifier == "anchors" and (self.latent_dim < 2 or self.anchor_temperature <= 0):
            raise ValueError(
                f"`classifier='anchors'` places the anchors in z's first two dimensions and divides by a "
                f"positive temperature; got latent_dim={self.latent_dim}, "
                f"anchor_temperature={self.anchor_temperature}."
            )
        if self.classifier_hidden < 1:
            raise ValueError(f"`classifier_hidden` must be positive, got {self.classifier_hidden}.")
