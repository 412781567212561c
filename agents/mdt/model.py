"""MDT's networks (pure ``nn.Module``s): observation encoders and the encoder-decoder transformer.

Shapes: B batch, N observation tokens (cameras, or 1 state token), D ``latent_dim``,
Ta action chunk, Da = 7 action dims. Faithful details (``mdt_spec.md`` section 2): weight-only
LayerNorms and bias-free MLP / output projections; a sigma-free encoder over
``[goal, obs_1 .. obs_N]`` with one learned position for the goal and one shared by all
observation tokens; decoder blocks with AdaLN ``shift + LN(x) * scale`` and gates from the
sigma embedding (no zero init), causal self-attention, and cross-attention that also uses
PyTorch's top-left causal mask (action i sees context tokens 0..i; ``causal_cross_attention``);
no action positions.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from agents.attention import attention
from agents.mdt.config import MDTConfig
from agents.vision import ResNet18GN
from mugil_envs.constants import ACTION_DIM, PROPRIO_DIM, STATE_DIM

__all__ = ["MDTTransformer", "ObservationEncoder", "SigmaEmbedding", "mlp"]


def mlp(din: int, hidden: int, dout: int, act: type[nn.Module] = nn.GELU, layers: int = 1) -> nn.Sequential:
    """``Linear -> act`` x ``layers`` then ``Linear(hidden -> dout)``."""
    mods: list[nn.Module] = []
    for i in range(layers):
        mods += [nn.Linear(din if i == 0 else hidden, hidden), act()]
    return nn.Sequential(*mods, nn.Linear(hidden, dout))


class ObservationEncoder(nn.Module):
    """Observation -> ``(B, N, D)`` features: a ResNet-18 (GN) per camera, or an MLP over proprio + state.

    Inputs are already preprocessed: CLIP-normalised images ``(B, 3, S, S)`` per camera key, or
    normalised ``proprio`` ``(B, 16)`` and ``state`` ``(B, STATE_DIM)``.
    """

    def __init__(self, config: MDTConfig):
        super().__init__()
        self.obs_mode = config.obs_mode
        if config.obs_mode == "rgb":
            self.keys = tuple(config.cameras)
            self.cameras = nn.ModuleDict({c: ResNet18GN(config.latent_dim, config.resnet_width) for c in self.keys})
        else:
            self.keys = ("state",)
            self.state = mlp(
                PROPRIO_DIM + STATE_DIM, config.state_hidden, config.latent_dim, nn.Mish, config.state_layers
            )

    @property
    def num_tokens(self) -> int:
        """N, the observation tokens per sample."""
        return len(self.keys)

    def forward(self, inputs: dict[str, torch.Tensor]) -> torch.Tensor:
        """``{camera: (B, 3, S, S)}`` or ``{"proprio", "state"}`` -> ``(B, N, D)``."""
        if self.obs_mode == "rgb":
            return torch.stack([self.cameras[c](inputs[c]) for c in self.keys], dim=1)
        return self.state(torch.cat([inputs["proprio"], inputs["state"]], dim=-1))[:, None]

    def with_goal(
        self, inputs: dict[str, torch.Tensor], goal_inputs: dict[str, torch.Tensor]
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`forward` and :meth:`encode_goal` in one pass of the static encoder over both batches."""
        b = len(next(iter(inputs.values())))
        if self.obs_mode != "rgb":
            both = self.forward({k: torch.cat([inputs[k], goal_inputs[k]]) for k in inputs})
            return both[:b], both[b:, 0]
        static = self.keys[0]
        joint = self.cameras[static](torch.cat([inputs[static], goal_inputs[static]]))
        tokens = [joint[:b], *(self.cameras[c](inputs[c]) for c in self.keys[1:])]
        return torch.stack(tokens, dim=1), joint[b:]

    def encode_goal(self, inputs: dict[str, torch.Tensor]) -> torch.Tensor:
        """A goal observation -> ``(B, D)`` with the first (static) encoder: the visual goal of CLA."""
        if self.obs_mode == "rgb":
            return self.cameras[self.keys[0]](inputs[self.keys[0]])
        return self.forward(inputs)[:, 0]


class _Attention(nn.Module):
    def __init__(self, dim: int, heads: int, attn_pdrop: float, resid_pdrop: float, causal: bool):
        super().__init__()
        self.heads, self.attn_pdrop, self.causal = heads, attn_pdrop, causal
        self.query, self.key, self.value = nn.Linear(dim, dim), nn.Linear(dim, dim), nn.Linear(dim, dim)
        self.proj = nn.Linear(dim, dim, bias=False)
        self.resid_drop = nn.Dropout(resid_pdrop)

    def forward(self, x: torch.Tensor, context: torch.Tensor | None = None) -> torch.Tensor:
        b, t, d = x.shape
        kv = x if context is None else context

        def split(y: torch.Tensor) -> torch.Tensor:
            return y.view(b, -1, self.heads, d // self.heads).transpose(1, 2)

        y = attention(
            split(self.query(x)),
            split(self.key(kv)),
            split(self.value(kv)),
            self.attn_pdrop if self.training else 0.0,
            self.causal,
        )
        return self.resid_drop(self.proj(y.transpose(1, 2).reshape(b, t, d)))


class _MLP(nn.Sequential):
    def __init__(self, dim: int, pdrop: float):
        super().__init__(
            nn.Linear(dim, 4 * dim, bias=False), nn.GELU(), nn.Linear(4 * dim, dim, bias=False), nn.Dropout(pdrop)
        )


class _EncoderBlock(nn.Module):
    def __init__(self, c: MDTConfig):
        super().__init__()
        self.ln1, self.ln2 = nn.LayerNorm(c.latent_dim, bias=False), nn.LayerNorm(c.latent_dim, bias=False)
        self.attn = _Attention(c.latent_dim, c.n_heads, c.attn_pdrop, c.resid_pdrop, causal=False)
        self.mlp = _MLP(c.latent_dim, c.mlp_pdrop)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x + self.attn(self.ln1(x))
        return x + self.mlp(self.ln2(x))


class _DecoderBlock(nn.Module):
    """MDT's ``ConditionedBlock``: AdaLN-modulated causal self-attention and MLP, plain cross-attention."""

    def __init__(self, c: MDTConfig):
        super().__init__()
        d = c.latent_dim
        self.ln1, self.ln2 = nn.LayerNorm(d, bias=False), nn.LayerNorm(d, bias=False)
        self.ln3 = nn.LayerNorm(d)
        self.self_attn = _Attention(d, c.n_heads, c.attn_pdrop, c.resid_pdrop, causal=True)
        self.cross_attn = _Attention(d, c.n_heads, c.attn_pdrop, c.resid_pdrop, causal=c.causal_cross_attention)
        self.mlp = _MLP(d, c.mlp_pdrop)
        self.adaln = nn.Sequential(nn.SiLU(), nn.Linear(d, 6 * d))

    def forward(self, x: torch.Tensor, context: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        shift1, scale1, gate1, shift2, scale2, gate2 = self.adaln(cond).chunk(6, dim=-1)
        x = x + gate1 * self.self_attn(shift1 + self.ln1(x) * scale1)
        x = x + self.cross_attn(self.ln3(x), context)
        return x + gate2 * self.mlp(shift2 + self.ln2(x) * scale2)


class SigmaEmbedding(nn.Module):
    """``c_noise (B,)`` -> ``(B, 1, D)``: sinusoidal features (D) -> Linear(D, 2D) -> Mish -> Linear(2D, D)."""

    def __init__(self, dim: int):
        super().__init__()
        half = dim // 2
        self.register_buffer("freqs", torch.exp(-math.log(10_000) * torch.arange(half) / (half - 1)), persistent=False)
        self.mlp = mlp(dim, 2 * dim, dim, nn.Mish)

    def forward(self, c_noise: torch.Tensor) -> torch.Tensor:
        """``(B,)`` -> ``(B, 1, D)``."""
        angles = c_noise[:, None].float() * self.freqs[None]
        return self.mlp(torch.cat([angles.sin(), angles.cos()], dim=-1))[:, None]


class MDTTransformer(nn.Module):
    """The encoder (goal + observation tokens -> latent context) and the sigma-conditioned action decoder.

    Args:
        config: the MDT configuration.
        lang_dim: width of the frozen language embeddings.
        num_obs_tokens: N, observation tokens per sample.
    """

    def __init__(self, config: MDTConfig, lang_dim: int, num_obs_tokens: int):
        super().__init__()
        d = config.latent_dim
        self.goal_emb = mlp(lang_dim, 2 * d, d)  # language goals (MDT's ``goal_emb``)
        self.image_goal_emb = mlp(d, 2 * d, d)  # visual goals of CLA (MDT routes them through ``lang_emb``)
        self.obs_emb = nn.ModuleList(nn.Linear(d, d) for _ in range(num_obs_tokens))  # ``tok_emb``, ``incam_embed``
        self.pos_emb = nn.Parameter(torch.zeros(1, 2, d))  # [goal position, position shared by observations]
        self.embed_drop = nn.Dropout(config.embed_pdrop)
        self.encoder = nn.ModuleList(_EncoderBlock(config) for _ in range(config.n_enc_layers))
        self.encoder_ln = nn.LayerNorm(d, bias=False)
        self.sigma_emb = SigmaEmbedding(d)
        self.action_emb = nn.Linear(ACTION_DIM, d)
        self.decoder = nn.ModuleList(_DecoderBlock(config) for _ in range(config.n_dec_layers))
        self.decoder_ln = nn.LayerNorm(d, bias=False)
        self.action_pred = nn.Linear(d, ACTION_DIM)
        self.apply(_init_linear)
        nn.init.normal_(self.pos_emb, std=0.02)

    def encode(self, goal: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        """Goal token ``(B, D)`` (``goal_emb`` / ``image_goal_emb`` output), obs ``(B, N, D)`` -> ``(B, 1 + N, D)``."""
        obs_tokens = torch.stack([proj(obs[:, i]) for i, proj in enumerate(self.obs_emb)], dim=1)
        x = torch.cat([goal[:, None] + self.pos_emb[:, :1], obs_tokens + self.pos_emb[:, 1:]], dim=1)
        x = self.embed_drop(x)
        for block in self.encoder:
            x = block(x)
        return self.encoder_ln(x)

    def decode(self, x_in: torch.Tensor, c_noise: torch.Tensor, context: torch.Tensor) -> torch.Tensor:
        """``F``: ``c_in x`` ``(B, Ta, Da)``, ``c_noise (B,)``, context ``(B, 1 + N, D)`` -> ``(B, Ta, Da)``."""
        cond = self.sigma_emb(c_noise)
        x = self.action_emb(x_in)
        for block in self.decoder:
            x = block(x, context, cond)
        return self.action_pred(self.decoder_ln(x))


def _init_linear(module: nn.Module) -> None:
    if isinstance(module, nn.Linear):
        nn.init.normal_(module.weight, std=0.02)
        if module.bias is not None:
            nn.init.zeros_(module.bias)
