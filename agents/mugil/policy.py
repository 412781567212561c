"""MuGIL = MDT + mixed language instructions + the subtask-aware loss (SAL).

The mixed strategy lives in the data (:class:`~agents.data.DemoDataset` draws the language mode
of every sample from ``language_ratios``); SAL pools the encoder's latent tokens (mean over the
goal and observation tokens; ``sal_input="observation"`` leaves the goal token out), classifies
the stage with a linear head over S classes, and adds ``sal_weight * CE`` to MDT's loss
(paper: lambda = 0.2, S = 4). Acting is MDT's (:class:`MuGILAgent` adds ``predict_stage``, for
``benchmarks.evaluate``'s ``predicted`` language).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from agents.data import DemoDataset
from agents.language import Vocabulary
from agents.mdt.policy import LossTerms, MDTAgent, MDTPolicy
from agents.mugil.config import MuGILConfig

__all__ = ["MuGILAgent", "MuGILPolicy"]


class MuGILPolicy(MDTPolicy):
    """MDT's policy with a stage-classification head on the pooled encoder latents.

    Args:
        config: the configuration.
        lang_dim: width of the language embeddings.
        num_stage_classes: S, the stage classes of the annotated data.
    """

    name = "mugil"
    config_class = MuGILConfig

    def __init__(self, config: MuGILConfig, lang_dim: int, num_stage_classes: int):
        super().__init__(config, lang_dim)
        if num_stage_classes < 2:
            raise ValueError(f"the subtask-aware loss needs num_stage_classes >= 2, got {num_stage_classes}")
        self.init_kwargs["num_stage_classes"] = num_stage_classes
        self.stage_head = nn.Linear(config.latent_dim, num_stage_classes) if config.sal_weight > 0 else None

    @classmethod
    def dataset_kwargs(cls, config: MuGILConfig) -> dict[str, Any]:
        """MDT's plus the language mode probabilities, the fine kind and the stage labels."""
        return {
            **super().dataset_kwargs(config),
            "language_ratios": config.language_ratios,
            "fine_kind": config.fine_kind,
            "need_labels": True,
        }

    @classmethod
    def policy_kwargs(cls, dataset: DemoDataset, vocabulary: Vocabulary) -> dict[str, Any]:
        """MDT's plus S from the data's ``num_stage_classes``."""
        return {**super().policy_kwargs(dataset, vocabulary), "num_stage_classes": dataset.num_stage_classes}

    def stage_logits(self, context: torch.Tensor) -> torch.Tensor:
        """Encoder context ``(B, 1 + N, D)`` -> stage logits ``(B, S)``."""
        if self.stage_head is None:
            raise RuntimeError("this MuGIL policy was trained without the subtask-aware loss (sal_weight = 0)")
        tokens = context if self.config.sal_input == "pooled" else context[:, 1:]  # token 0: the language goal
        return self.stage_head(tokens.mean(dim=1))

    def loss_terms(
        self,
        batch: dict[str, torch.Tensor],
        obs_features: torch.Tensor,
        context: torch.Tensor,
        goal: torch.Tensor | None = None,
    ) -> LossTerms:
        """MDT's terms plus ``sal`` = cross-entropy of the stage head."""
        terms = super().loss_terms(batch, obs_features, context, goal)
        if self.stage_head is not None:
            terms["sal"] = (self.config.sal_weight, F.cross_entropy(self.stage_logits(context), batch["stage"]))
        return terms


class MuGILAgent(MDTAgent):
    """:class:`~agents.mdt.policy.MDTAgent` for a :class:`MuGILPolicy`, which also names the current stage."""

    name = "mugil"

    @property
    def num_stage_classes(self) -> int:
        """S, the classes of :meth:`predict_stage` (the annotated data's)."""
        return int(self.policy.init_kwargs["num_stage_classes"])

    @torch.no_grad()
    def predict_stage(self, obs: dict[str, np.ndarray], language: str) -> int:
        """The stage head's class for one observation and instruction, in ``[0, S)``.

        With the annotator's labels this is the fine-instruction segment index ``j`` when a task has
        at most S segments (every LIBERO-Object task), else ``floor(j * S / K)``; the evaluator feeds
        the first stage of the class's range (:func:`mugil_envs.annotate.first_segment_of_class`).
        """
        policy = self.policy
        features = policy.features(policy.observation_inputs(self._batch(obs)))
        return int(policy.stage_logits(policy.encode(features, self._language(language))).argmax(-1)[0])
