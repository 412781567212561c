"""MDT as a trainable policy (losses, sampling) and as an :class:`~agents.base.Agent` (action chunks).

Training goal = language (the paper's primary goal condition); the visual goal is used only by
CLA, as the paper keeps it "for auxiliary objectives introduced in MDT". One step:

1. observation features from the ResNets (or the state MLP), with random shifts;
2. context = encoder([goal_emb(language), obs tokens]);
3. diffusion loss (EDM, truncated log-logistic sigma) of the decoder on the action chunk;
4. MGF: masked patches of the frames ``mgf_offset`` steps ahead from the context;
5. CLA: symmetric InfoNCE between the static-token latent of the language pass and of a second
   encoder pass whose goal token is the goal observation (through the static encoder and
   ``image_goal_emb``), gathered over all processes.

``L = L_diff + mgf_weight * L_MGF + cla_weight * L_CLA`` (paper: alpha = beta = 0.1).
"""

from __future__ import annotations

import contextlib
import math
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
import torch.nn.functional as F
from torch import nn

from agents.attention import precision_context
from agents.base import ChunkedAgent
from agents.data import FUTURE, GOAL, DemoDataset
from agents.language import Vocabulary
from agents.mdt.config import MDTConfig
from agents.mdt.diffusion import ddim_sample, edm_loss, exponential_sigmas, sample_log_logistic
from agents.mdt.foresight import MaskedForesight
from agents.mdt.model import MDTTransformer, ObservationEncoder
from agents.normalizer import Normalizer
from agents.vision import prepare_images
from mugil_envs import constants as C

__all__ = ["MDTAgent", "MDTPolicy"]

LossTerms = dict[str, tuple[float, torch.Tensor]]
"""Loss name -> (weight, scalar value)."""


class MDTPolicy(nn.Module):
    """MDT's networks, losses and DDIM sampler.

    Args:
        config: the configuration.
        lang_dim: width of the language embeddings (``Vocabulary.dim``).
    """

    name = "mdt"
    config_class = MDTConfig

    def __init__(self, config: MDTConfig, lang_dim: int):
        super().__init__()
        self.config = config
        self.init_kwargs: dict[str, Any] = {"lang_dim": lang_dim}
        """Constructor arguments besides ``config`` (stored in checkpoints)."""
        low_dim = {C.OBS_PROPRIO: C.PROPRIO_DIM, C.OBS_STATE: C.STATE_DIM}
        self.normalizer = Normalizer(low_dim if config.obs_mode == "state" else {})
        self.obs_encoder = ObservationEncoder(config)
        self.transformer = MDTTransformer(config, lang_dim, self.obs_encoder.num_tokens)
        self.foresight = None
        if config.mgf_weight > 0:
            self.foresight = MaskedForesight(
                config.latent_dim,
                len(config.cameras),
                config.mgf_image_size,
                config.mgf_patch,
                config.mgf_dim,
                config.mgf_layers,
                config.mgf_heads,
                config.mgf_mask_ratio,
            )
        self.logit_scale = nn.Parameter(torch.tensor(math.log(1 / 0.07))) if config.cla_weight > 0 else None
        sigmas = exponential_sigmas(config.sampling_steps, config.sigma_min, config.sigma_max)
        self.register_buffer("sampling_sigmas", sigmas, persistent=False)

    # -- construction from data --

    @classmethod
    def dataset_kwargs(cls, config: MDTConfig) -> dict[str, Any]:
        """:class:`~agents.data.DemoDataset` arguments for this policy: coarse language only, no labels."""
        return {
            "obs_mode": config.obs_mode,
            "cameras": config.cameras,
            "chunk": config.chunk,
            "future_offset": config.mgf_offset if config.mgf_weight > 0 else None,
            "goal_window": config.goal_window if config.cla_weight > 0 else None,
        }

    @classmethod
    def policy_kwargs(cls, dataset: DemoDataset, vocabulary: Vocabulary) -> dict[str, Any]:
        """Constructor arguments besides the config that depend on the data."""
        return {"lang_dim": vocabulary.dim}

    # -- forward pieces --

    def observation_inputs(
        self,
        batch: dict[str, torch.Tensor],
        prefix: str = "",
        augment: bool = False,
        cameras: tuple[str, ...] | None = None,
    ) -> dict:
        """Encoder inputs from a batch's raw ``prefix + key`` entries (uint8 frames of ``cameras``, or low-dim)."""
        c = self.config
        if c.obs_mode == "rgb":
            pads = c.shift_pads if augment else dict.fromkeys(c.cameras, 0)
            return {
                cam: prepare_images(batch[prefix + C.CAMERA_KEYS[cam]], c.image_sizes[cam], pads[cam])
                for cam in cameras or c.cameras
            }
        return {k: self.normalizer.normalize(k, batch[prefix + k].float()) for k in (C.OBS_PROPRIO, C.OBS_STATE)}

    def precision(self) -> contextlib.AbstractContextManager:
        """The networks' precision context: the config's (``bf16``: autocast) in training mode, float32 in eval mode.

        Acting runs in float32: the weights are float32 either way, and at one observation per call bf16 is
        slower on a CPU (``benchmarks/perf/results/train_speed.md``, the chunk latency).
        """
        return precision_context(self.config.precision if self.training else "fp32", self.sampling_sigmas.device)

    def encode(self, obs_features: torch.Tensor, language: torch.Tensor) -> torch.Tensor:
        """Context ``(B, 1 + N, D)`` from observation features ``(B, N, D)`` and language embeddings ``(B, L)``."""
        with self.precision():
            return self.transformer.encode(self.transformer.goal_emb(language), obs_features).float()

    def features(self, inputs: dict[str, torch.Tensor]) -> torch.Tensor:
        """Observation features ``(B, N, D)`` (float32) from :meth:`observation_inputs`."""
        with self.precision():
            return self.obs_encoder(inputs).float()

    def features_and_goal(
        self, inputs: dict[str, torch.Tensor], goal_inputs: dict[str, torch.Tensor]
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`features` and CLA's goal features ``(B, D)``, the static encoder run once over both batches."""
        with self.precision():
            features, goal = self.obs_encoder.with_goal(inputs, goal_inputs)
        return features.float(), goal.float()

    def decode(self, x_in: torch.Tensor, c_noise: torch.Tensor, context: torch.Tensor) -> torch.Tensor:
        """The decoder ``F`` (float32 output): ``c_in x`` ``(B, Ta, 7)``, ``c_noise (B,)``, context."""
        with self.precision():
            return self.transformer.decode(x_in, c_noise, context).float()

    def loss_terms(
        self,
        batch: dict[str, torch.Tensor],
        obs_features: torch.Tensor,
        context: torch.Tensor,
        goal: torch.Tensor | None = None,
    ) -> LossTerms:
        """The weighted loss terms of one batch (MuGIL adds its own); ``goal``: CLA's goal features, if computed."""
        c = self.config
        actions = batch["action"]
        sigma = sample_log_logistic(len(actions), c.sigma_sample_loc, c.sigma_sample_scale, c.sigma_min, c.sigma_max)
        sigma = sigma.to(actions)

        def network(x_in: torch.Tensor, c_noise: torch.Tensor) -> torch.Tensor:
            return self.decode(x_in, c_noise, context)

        terms: LossTerms = {
            "diffusion": (1.0, edm_loss(network, actions, sigma, torch.randn_like(actions), c.sigma_data))
        }
        if self.foresight is not None:
            future = [prepare_images(batch[FUTURE + C.CAMERA_KEYS[cam]], c.mgf_image_size) for cam in c.cameras]
            with self.precision():
                terms["mgf"] = (c.mgf_weight, self.foresight(context, future).float())
        if self.logit_scale is not None:
            terms["cla"] = (c.cla_weight, self.cla_loss(batch, obs_features, context, goal))
        return terms

    def goal_inputs(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """Encoder inputs of CLA's goal observation (the static camera, shifted in training, or the low-dim state)."""
        return self.observation_inputs(batch, GOAL, augment=self.training, cameras=self.config.cameras[:1])

    def cla_loss(
        self,
        batch: dict[str, torch.Tensor],
        obs_features: torch.Tensor,
        context: torch.Tensor,
        goal: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Symmetric InfoNCE between the static-token latents of the language and the visual-goal pass.

        ``goal``: the goal observation's features ``(B, D)`` (:meth:`features_and_goal`); encoded here if None.
        """
        with self.precision():
            if goal is None:
                goal = self.obs_encoder.encode_goal(self.goal_inputs(batch))
            visual = self.transformer.encode(self.transformer.image_goal_emb(goal), obs_features).float()
        z_visual, z_language = F.normalize(visual[:, 1], dim=-1), F.normalize(context[:, 1], dim=-1)
        if dist.is_available() and dist.is_initialized() and dist.get_world_size() > 1:
            from torch.distributed.nn.functional import all_gather  # differentiable: negatives from every process

            z_visual, z_language = torch.cat(all_gather(z_visual)), torch.cat(all_gather(z_language))
        logits = self.logit_scale.exp() * z_visual @ z_language.T
        labels = torch.arange(len(logits), device=logits.device)
        return (F.cross_entropy(logits, labels) + F.cross_entropy(logits.T, labels)) / 2

    # -- the interface --

    def compute_loss(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """Total training loss and its terms (unweighted) for a batch from :class:`~agents.data.DemoDataset`."""
        inputs = self.observation_inputs(batch, augment=self.training)
        goal = None
        if self.logit_scale is not None:  # CLA's goal observation through the same encoder pass
            features, goal = self.features_and_goal(inputs, self.goal_inputs(batch))
        else:
            features = self.features(inputs)
        context = self.encode(features, batch["language"])
        terms = self.loss_terms(batch, features, context, goal)
        loss = sum(weight * value for weight, value in terms.values())
        metrics = {name: float(value.detach()) for name, (_, value) in terms.items()}
        metrics["loss"] = float(loss.detach())
        return loss, metrics

    @torch.inference_mode()
    def sample(
        self,
        batch: dict[str, torch.Tensor],
        language: torch.Tensor,
        generator: torch.Generator | None = None,
        noise: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Action chunks ``(B, Ta, 7)`` by DDIM from ``N(0, sigma_max^2)``; the encoder runs once for all steps.

        ``noise``: the standard normal draws ``(B, Ta, 7)`` to start from (default: drawn from ``generator``).
        """
        context = self.encode(self.features(self.observation_inputs(batch)), language)
        c = self.config
        if noise is None:
            noise = torch.randn(len(context), c.chunk, C.ACTION_DIM, generator=generator)
        noise = noise.to(context)

        def network(x_in: torch.Tensor, c_noise: torch.Tensor) -> torch.Tensor:
            return self.decode(x_in, c_noise, context)

        return ddim_sample(network, noise * c.sigma_max, self.sampling_sigmas, c.sigma_data)

    def num_parameters(self) -> int:
        """Trainable parameters."""
        return sum(p.numel() for p in self.parameters() if p.requires_grad)


class MDTAgent(ChunkedAgent):
    """A trained :class:`MDTPolicy` (EMA weights) behind the runner's interface; chunks execute whole.

    Args:
        policy: the policy (put in eval mode).
        vocabulary: instruction embeddings; unseen instructions are embedded on first use.
        env_kwargs: ``gymnasium.make`` keyword arguments of an env whose observations match training.
        seed: seed of an own generator for the sampling noise (same seed, same actions); ``None``
            draws from torch's global generator, which ``benchmarks.evaluate`` seeds per episode.
        device: where the policy runs (default: its parameters' device).
        execute_steps: actions of each chunk executed before re-planning (default: the config's).
    """

    name = "mdt"

    def __init__(
        self,
        policy: MDTPolicy,
        vocabulary: Vocabulary,
        env_kwargs: dict[str, Any],
        seed: int | None = None,
        device: str | torch.device | None = None,
        execute_steps: int | None = None,
    ):
        super().__init__(execute_steps if execute_steps is not None else policy.config.execute_steps)
        self.device = torch.device(device) if device is not None else next(policy.parameters()).device
        self.policy = policy.to(self.device).eval()
        self.vocabulary = vocabulary
        self.env_kwargs = dict(env_kwargs)
        self.seed = seed
        self._generator = None if seed is None else torch.Generator().manual_seed(seed)

    def _batch(self, obs: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
        c = self.policy.config
        keys = [C.CAMERA_KEYS[cam] for cam in c.cameras] if c.obs_mode == "rgb" else [C.OBS_PROPRIO, C.OBS_STATE]
        missing = [k for k in keys if k not in obs]
        if missing:
            raise ValueError(
                f"{self.name}: observation lacks {missing} (trained on {keys}; build the env with "
                f"agent.env_kwargs = {self.env_kwargs}), got keys {sorted(obs)}"
            )
        return {k: torch.as_tensor(np.asarray(obs[k]))[None].to(self.device) for k in keys}

    def _language(self, language: str) -> torch.Tensor:
        return self.vocabulary.lookup(language)[None].to(self.device)

    def predict_action_chunk(self, obs: dict[str, np.ndarray], language: str) -> np.ndarray:
        """float32 ``(chunk, 7)`` for one unbatched observation dict and instruction string."""
        chunk = self.policy.sample(self._batch(obs), self._language(language), self._generator)
        return chunk[0].float().cpu().numpy()

    def predict_action_chunks(
        self, observations: list[dict[str, np.ndarray]], languages: list[str], generators: list[torch.Generator | None]
    ) -> np.ndarray:
        """float32 ``(B, chunk, 7)``: one policy pass over ``B`` observations of ``B`` episodes.

        Each episode's noise comes from its own generator (``None``: torch's global one), drawn as
        :meth:`predict_action_chunk` draws it, so a chunk is what that episode would have got alone, up to
        the float rounding of a batched pass.
        """
        if not len(observations) == len(languages) == len(generators) > 0:
            raise ValueError(
                f"need as many observations, languages and generators (>= 1), got "
                f"{len(observations)}, {len(languages)}, {len(generators)}"
            )
        c = self.policy.config
        batches = [self._batch(obs) for obs in observations]
        batch = {k: torch.cat([b[k] for b in batches]) for k in batches[0]}
        language = torch.cat([self._language(text) for text in languages])
        noise = torch.cat([torch.randn(1, c.chunk, C.ACTION_DIM, generator=g) for g in generators])
        return self.policy.sample(batch, language, noise=noise).float().cpu().numpy()
