"""MDT's configuration: model, diffusion, auxiliary losses and optimisation in one dataclass.

Defaults are the ``paper`` preset, i.e. the paper's Table I (which is MDT's released CALVIN
configuration; docs/agents.md lists the presets). ``MDTConfig.preset(name)`` gives the
presets:

* ``paper``: Table I with the paper's observations: the experiments train every method "with
  the observation images from the static camera", so one agentview ResNet-18 (66.1 M trainable
  parameters with MuGIL's stage head). CLIP ViT-B/32 language goals, 224 px images, 50 epochs
  of 1000 steps (MDT's ``limit_train_batches``) at batch 64.
* ``paper-2cam``: the same with MDT's static *and* gripper cameras (112 px wrist). Table I's
  78.3 M trainable parameters are this count (ours: 77.8 M; MDT's unused 0.5 M ``proprio_emb``
  is not built), so the table describes MDT's two-camera network while the text uses one.
* ``quick``: the study's network (``benchmarks.study``): privileged ``state`` observations
  (proprio + object poses) through the MLP state encoder, a 128-wide transformer with 2 encoder
  / 3 decoder layers (1.9 M parameters), batch 128, 4000 steps, every action attending to the
  whole context, re-planning every 5 steps. MGF needs images, so it is off with state
  observations; CLA aligns against the goal *state*. The image variant (``--set obs_mode=rgb
  --set mgf_weight=0.1``: one 64 px camera, ResNet-18 of width 16, MGF at 64 px) is several times
  slower to train (``benchmarks/perf/results/train_speed.md``).
* ``smoke``: a tiny image model for CI (both 32 px cameras, all losses), 80 steps.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from agents.attention import PRECISIONS
from agents.language import ENCODERS
from mugil_envs.constants import CAMERA_KEYS

__all__ = ["MDTConfig"]

OBS_MODES = ("rgb", "state")


@dataclass
class MDTConfig:
    """Hyperparameters of MDT (Reuss et al., RSS 2024) as used by the MuGIL paper.

    Every field is JSON-serialisable (``dataclasses.asdict``) and stored in checkpoints.
    """

    # -- observations --
    obs_mode: str = "rgb"
    """``rgb``: one ResNet-18 token per camera; ``state``: one MLP token from ``proprio`` + ``state``."""
    cameras: tuple[str, ...] = ("agentview", "eye_in_hand")
    """Cameras of ``obs_mode="rgb"`` (first = static, whose encoder also embeds goal images)."""
    image_size: int = 224
    """Static (agentview) image side after resizing (MDT LIBERO: 224)."""
    wrist_image_size: int = 112
    """Wrist (eye-in-hand) image side after resizing (MDT LIBERO: 112)."""
    shift_pad: int = 10
    """Random-shift augmentation pad of the static images (MDT: 10)."""
    wrist_shift_pad: int = 4
    """Random-shift augmentation pad of the wrist images (MDT: 4)."""
    resnet_width: int = 64
    """First-stage channels of the ResNet-18 (64 = ResNet-18; smaller = a narrow CPU variant)."""
    state_hidden: int = 256
    """Hidden width of the MLP state encoder (``obs_mode="state"``)."""
    state_layers: int = 2
    """Hidden layers of the MLP state encoder."""
    # -- language --
    language_encoder: str = "clip"
    """Frozen text encoder (``agents.language.ENCODERS``): ``clip`` ViT-B/32 (Table I) or ``minilm`` (offline)."""
    # -- transformer --
    latent_dim: int = 512
    """Token width (Table I: hidden dimension 512)."""
    n_heads: int = 8
    """Attention heads (Table I: 8)."""
    n_enc_layers: int = 4
    """Encoder layers (Table I: 4)."""
    n_dec_layers: int = 6
    """Decoder layers (Table I: 6)."""
    attn_pdrop: float = 0.3
    """Dropout on attention probabilities (Table I: 0.3)."""
    resid_pdrop: float = 0.1
    """Dropout after attention output projections (Table I: 0.1)."""
    mlp_pdrop: float = 0.05
    """Dropout after MLP outputs (Table I: 0.05)."""
    embed_pdrop: float = 0.0
    """Dropout on the encoder's input tokens (Table I: input dropout 0)."""
    causal_cross_attention: bool = True
    """MDT's top-left causal mask on the decoder's cross-attention: action i attends to context tokens
    0..i, so with ``[goal, obs]`` the chunk's first action never sees the observation. ``True`` is MDT's
    code (parity); ``False`` lets every action attend to the whole context."""
    # -- actions and diffusion --
    chunk: int = 10
    """Action chunk length (Table I: 10)."""
    execute_steps: int = 10
    """Actions of each chunk executed before re-planning (MDT: the whole chunk)."""
    sigma_data: float = 0.5
    """EDM data standard deviation (Table I: sigma_t 0.5)."""
    sigma_min: float = 0.001
    """Smallest noise level (Table I)."""
    sigma_max: float = 80.0
    """Largest noise level (Table I)."""
    sigma_sample_scale: float = 0.5
    """Scale of the truncated log-logistic training noise density (location ln sigma_data)."""
    sampling_steps: int = 10
    """DDIM steps on the exponential schedule (MDT: 10)."""
    # -- Masked Generative Foresight --
    mgf_weight: float = 0.1
    """alpha of the MGF loss (paper: 0.1); needs ``obs_mode="rgb"``."""
    mgf_offset: int = 3
    """Foresight distance v in steps (MDT: 3)."""
    mgf_image_size: int = 112
    """Side of the predicted future frames (MDT: 112)."""
    mgf_patch: int = 16
    """Patch side (MDT: 16, i.e. 7 x 7 patches at 112 px)."""
    mgf_mask_ratio: float = 0.75
    """Share of masked patches (MDT: 0.75)."""
    mgf_dim: int = 192
    """MGF decoder width (MDT: 192)."""
    mgf_layers: int = 6
    """MGF decoder blocks (MDT: 6)."""
    mgf_heads: int = 8
    """MGF decoder heads (MDT: 8)."""
    # -- Contrastive Latent Alignment --
    cla_weight: float = 0.1
    """beta of the CLA loss (paper: 0.1)."""
    goal_window: int = 49
    """Goal frames are drawn uniformly 1..goal_window steps ahead, clipped at the episode end (Table I: 49)."""
    # -- optimisation --
    batch_size: int = 64
    """Samples per optimiser step, over all processes (Table I: 64)."""
    lr: float = 1e-4
    """Peak learning rate (Table I)."""
    betas: tuple[float, float] = (0.9, 0.9)
    """AdamW betas (Table I)."""
    weight_decay: float = 0.05
    """AdamW weight decay of every parameter group (Table I: 0.05 and 'other' 0.05)."""
    epochs: int = 50
    """Training epochs (Table I: 50)."""
    steps_per_epoch: int = 1000
    """Optimiser steps per epoch (MDT's ``limit_train_batches``: 50 x 1000 = its 50k-step LR schedule); 0 = one
    pass over the training data (``len(data) // batch_size`` steps, resolved when training starts and stored
    resolved), so ``epochs`` counts passes over the demo frames."""
    lr_phases: tuple[float, float, float] = (0.02, 0.08, 0.9)
    """Tri-stage LR schedule: shares of warm-up, hold and cosine decay (MDT)."""
    lr_init_scale: float = 0.1
    """Warm-up starts at ``lr * lr_init_scale`` (MDT: 1e-5)."""
    lr_final_scale: float = 1e-6
    """Cosine decay ends at ``lr * lr_final_scale`` (MDT)."""
    ema_max_decay: float = 0.9999
    """EMA decay ``min(max, 1 - (1 + step)^(-2/3))``; evaluation uses the EMA weights (MDT)."""
    seed: int = 0
    """Seed of initialisation, sampling of data and noise."""
    precision: str = "fp32"
    """``fp32``, or ``bf16``: autocast of the networks' matmuls and convolutions to bfloat16 (weights, optimiser
    state, normalisations, softmax and losses stay float32; ``agents.attention``). 2-5x faster matmuls on CPUs with
    ``avx512_bf16`` (and GPUs); elsewhere emulated and slow."""

    def __post_init__(self) -> None:
        self.cameras = tuple(self.cameras)
        self.betas = tuple(self.betas)
        self.lr_phases = tuple(self.lr_phases)
        if self.obs_mode not in OBS_MODES:
            raise ValueError(f"obs_mode must be one of {list(OBS_MODES)}, got {self.obs_mode!r}")
        unknown = [c for c in self.cameras if c not in CAMERA_KEYS]
        if unknown:
            raise ValueError(f"cameras must be a subset of {list(CAMERA_KEYS)}, got {list(self.cameras)}")
        if self.obs_mode == "rgb" and not self.cameras:
            raise ValueError("obs_mode='rgb' needs at least one camera, got cameras=()")
        if self.precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {list(PRECISIONS)}, got {self.precision!r}")
        if self.language_encoder not in ENCODERS:
            raise ValueError(f"language_encoder must be one of {sorted(ENCODERS)}, got {self.language_encoder!r}")
        for name in ("image_size", "latent_dim", "n_heads", "n_enc_layers", "n_dec_layers", "resnet_width"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not self.lr > 0:
            raise ValueError(f"lr must be > 0, got {self.lr}")
        if self.latent_dim % self.n_heads:
            raise ValueError(f"latent_dim {self.latent_dim} must be divisible by n_heads {self.n_heads}")
        if self.mgf_weight > 0 and self.obs_mode != "rgb":
            raise ValueError(f"MGF predicts future images: mgf_weight must be 0 with obs_mode={self.obs_mode!r}")
        if self.mgf_weight > 0 and (self.mgf_image_size % self.mgf_patch or self.mgf_dim % self.mgf_heads):
            raise ValueError(
                f"mgf_image_size {self.mgf_image_size} must be a multiple of mgf_patch {self.mgf_patch} and "
                f"mgf_dim {self.mgf_dim} of mgf_heads {self.mgf_heads}"
            )
        if not 0.0 < self.mgf_mask_ratio < 1.0:
            raise ValueError(f"mgf_mask_ratio must be in (0, 1), got {self.mgf_mask_ratio}")
        if abs(sum(self.lr_phases) - 1.0) > 1e-6 or min(self.lr_phases) < 0:
            raise ValueError(f"lr_phases must be three non-negative shares summing to 1, got {self.lr_phases}")
        if not 0 < self.sigma_min < self.sigma_max:
            raise ValueError(f"need 0 < sigma_min < sigma_max, got {self.sigma_min}, {self.sigma_max}")
        for name in ("chunk", "batch_size", "epochs", "sampling_steps", "goal_window"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.steps_per_epoch < 0:
            raise ValueError(
                f"steps_per_epoch must be >= 1, or 0 for one pass over the data; got {self.steps_per_epoch}"
            )
        if not 1 <= self.execute_steps <= self.chunk:
            raise ValueError(f"execute_steps must lie in [1, chunk={self.chunk}], got {self.execute_steps}")

    @property
    def max_steps(self) -> int:
        """Total optimiser steps, ``epochs * steps_per_epoch`` (0 while ``steps_per_epoch`` awaits the data)."""
        return self.epochs * self.steps_per_epoch

    def for_data(self, num_samples: int) -> MDTConfig:
        """This config with ``steps_per_epoch = 0`` resolved to one pass over ``num_samples`` (else itself)."""
        if self.steps_per_epoch:
            return self
        if num_samples < self.batch_size:
            raise ValueError(f"one pass over {num_samples} samples cannot fill a batch of {self.batch_size}")
        return dataclasses.replace(self, steps_per_epoch=num_samples // self.batch_size)

    @property
    def sigma_sample_loc(self) -> float:
        """Location of the training noise density, ``ln sigma_data`` (MDT)."""
        return math.log(self.sigma_data)

    @property
    def image_sizes(self) -> dict[str, int]:
        """Camera -> image side of the policy's inputs."""
        return {c: self.image_size if c == "agentview" else self.wrist_image_size for c in self.cameras}

    @property
    def shift_pads(self) -> dict[str, int]:
        """Camera -> random-shift pad."""
        return {c: self.shift_pad if c == "agentview" else self.wrist_shift_pad for c in self.cameras}

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> MDTConfig:
        """A preset of :data:`PRESETS` by name, with field ``overrides`` on top."""
        if name not in PRESETS:
            raise ValueError(f"preset must be one of {list(PRESETS)}, got {name!r}")
        return cls.from_dict({**PRESETS[name], **overrides})

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> MDTConfig:
        """Build from ``asdict`` output (or overrides), rejecting unknown fields by name."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ValueError(f"unknown {cls.__name__} fields {unknown}; known: {sorted(names)}")
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready field values."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


PRESETS: dict[str, dict[str, Any]] = {
    "paper": {"cameras": ("agentview",)},
    "paper-2cam": {"cameras": ("agentview", "eye_in_hand")},
    "quick": {
        "obs_mode": "state",
        "causal_cross_attention": False,  # every action of a chunk sees the observation token
        "execute_steps": 5,  # re-plan every 5 steps (LIBERO-Object, 40 episodes: 75% against 65% executing 10)
        "language_encoder": "minilm",
        "latent_dim": 128,
        "n_heads": 4,
        "n_enc_layers": 2,
        "n_dec_layers": 3,
        "state_hidden": 256,
        "mgf_weight": 0.0,
        "batch_size": 128,
        "lr": 3e-4,
        "epochs": 8,
        "steps_per_epoch": 500,
        # the image variant (``--set obs_mode=rgb --set mgf_weight=0.1``): one 64 px camera, a narrow ResNet
        "cameras": ("agentview",),
        "image_size": 64,
        "shift_pad": 4,
        "resnet_width": 16,
        "mgf_image_size": 64,
        "mgf_patch": 8,
        "mgf_dim": 96,
        "mgf_layers": 2,
        "mgf_heads": 4,
    },
    "smoke": {
        "obs_mode": "rgb",
        "cameras": ("agentview", "eye_in_hand"),
        "image_size": 32,
        "wrist_image_size": 32,
        "shift_pad": 2,
        "wrist_shift_pad": 2,
        "resnet_width": 8,
        "language_encoder": "minilm",
        "latent_dim": 64,
        "n_heads": 4,
        "n_enc_layers": 1,
        "n_dec_layers": 2,
        "mgf_image_size": 32,
        "mgf_patch": 8,
        "mgf_dim": 32,
        "mgf_layers": 1,
        "mgf_heads": 4,
        "batch_size": 16,
        "lr": 1e-3,
        "epochs": 2,
        "steps_per_epoch": 40,
    },
}
"""Preset -> field overrides of the defaults (``paper-2cam`` = the defaults)."""
