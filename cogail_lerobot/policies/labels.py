"""Carry the dataset's label columns through the project's processor pipelines as complementary data.

Every policy pipeline starts with a converter from the batch to a transition; LeRobot's
``batch_to_transition`` keeps ``observation.*``, ``action``, ``next.*``, ``*_is_pad`` and a fixed tuple of
index keys, and silently drops any other column. The project's preprocessors end with a
``LabelColumnsProcessorStep``, whose ``batch_to_transition`` keeps ``strategy_label`` and ``role_label``
too, and start with it. The step changes nothing in the transition; it is what a saved pipeline
remembers of its converter (LeRobot saves steps, not converters), so a pipeline rebuilt from a checkpoint
starts with it again (``lerobot_compat.start_pipelines_with_step_converters``). ``policy.forward`` then
receives the labels and no network reads them: only the losses that need them (alpha-1's classifier)
do. Other policies' pipelines hold no such step and keep LeRobot's converter as it is.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from lerobot.configs import PipelineFeatureType, PolicyFeature
from lerobot.processor import (
    EnvTransition,
    PolicyAction,
    PolicyProcessorPipeline,
    ProcessorStep,
    ProcessorStepRegistry,
    TransitionKey,
    batch_to_transition,
)

from cogail_lerobot.data.schema import LABEL_KEYS
from cogail_lerobot.lerobot_compat import start_pipelines_with_step_converters

LABEL_COLUMNS_STEP = "cogail_label_columns"
"""Registry name of ``LabelColumnsProcessorStep`` in a saved ``policy_preprocessor.json``."""


@ProcessorStepRegistry.register(name=LABEL_COLUMNS_STEP)
@dataclass
class LabelColumnsProcessorStep(ProcessorStep):
    """Declares that its pipeline's batches keep the label columns ``keys`` as complementary data."""

    keys: list[str] = field(default_factory=lambda: list(LABEL_KEYS))

    def batch_to_transition(self, batch: dict[str, Any]) -> EnvTransition:
        """LeRobot's ``batch_to_transition``, plus the label columns of ``batch`` as complementary data."""
        transition = batch_to_transition(batch)
        labels = {key: batch[key] for key in self.keys if key in batch}
        if labels:
            transition[TransitionKey.COMPLEMENTARY_DATA] = {
                **transition[TransitionKey.COMPLEMENTARY_DATA],
                **labels,
            }
        return transition

    def __call__(self, transition: EnvTransition) -> EnvTransition:
        return transition

    def get_config(self) -> dict[str, Any]:
        return {"keys": list(self.keys)}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


start_pipelines_with_step_converters(LabelColumnsProcessorStep)


def with_label_columns(
    preprocessor: PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    postprocessor: PolicyProcessorPipeline[PolicyAction, PolicyAction],
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """The pipelines with the preprocessor keeping the label columns (its step last, so the other
    steps keep their indices and state-file names)."""
    step = LabelColumnsProcessorStep()
    carrying = PolicyProcessorPipeline[dict[str, Any], dict[str, Any]](
        steps=[*preprocessor.steps, step],
        name=preprocessor.name,
        to_transition=step.batch_to_transition,
        to_output=preprocessor.to_output,
    )
    return carrying, postprocessor
