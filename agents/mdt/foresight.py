"""Masked Generative Foresight (MGF): reconstruct masked patches of future frames from the encoder's latents.

MDT's ``MaskedTransformerDecoder`` (``mdt_spec.md`` section 4.1): future frames are patchified
(Conv2d, kernel = stride = patch) with a fixed 2-D sin-cos position embedding; the same random
75 % of patches is masked in every image of a sample and replaced by a learned mask token; the
position embedding is added again, plus a learned per-image embedding; the projected encoder
context tokens are prepended; Voltron blocks (RMSNorm, MHSA, SwishGLU, LayerScale) decode; the
loss is the per-patch MSE on masked patches of the CLIP-normalised pixels (no per-patch
normalisation), averaged over images. Only training uses it.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from agents.attention import attention

__all__ = ["MaskedForesight", "patchify", "sincos_2d"]


def sincos_2d(dim: int, grid: int) -> torch.Tensor:
    """MAE's fixed 2-D sin-cos position embedding: ``(grid * grid, dim)`` (half for rows, half for columns)."""
    if dim % 4:
        raise ValueError(f"sin-cos position embedding needs dim divisible by 4, got {dim}")
    omega = 1.0 / 10_000 ** (torch.arange(dim // 4, dtype=torch.float64) / (dim / 4))
    ys, xs = torch.meshgrid(
        torch.arange(grid, dtype=torch.float64), torch.arange(grid, dtype=torch.float64), indexing="ij"
    )

    def embed(pos: torch.Tensor) -> torch.Tensor:
        angles = pos.reshape(-1, 1) * omega[None]
        return torch.cat([angles.sin(), angles.cos()], dim=1)

    return torch.cat([embed(xs), embed(ys)], dim=1).float()


def patchify(images: torch.Tensor, patch: int) -> torch.Tensor:
    """``(B, 3, H, W)`` -> ``(B, H/p * W/p, p * p * 3)`` in ``(ph pw c)`` order."""
    b, c, h, w = images.shape
    x = images.reshape(b, c, h // patch, patch, w // patch, patch)
    return x.permute(0, 2, 4, 3, 5, 1).reshape(b, (h // patch) * (w // patch), patch * patch * c)


class _VoltronBlock(nn.Module):
    def __init__(self, dim: int, heads: int):
        super().__init__()
        self.heads = heads
        self.norm1, self.norm2 = nn.RMSNorm(dim, eps=1e-8), nn.RMSNorm(dim, eps=1e-8)
        self.qkv, self.proj = nn.Linear(dim, 3 * dim), nn.Linear(dim, dim)
        self.scale1, self.scale2 = nn.Parameter(torch.full((dim,), 0.1)), nn.Parameter(torch.full((dim,), 0.1))
        self.glu, self.out = nn.Linear(dim, 2 * 4 * dim), nn.Linear(4 * dim, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, t, d = x.shape
        q, k, v = self.qkv(self.norm1(x)).view(b, t, 3, self.heads, d // self.heads).permute(2, 0, 3, 1, 4)
        y = attention(q, k, v).transpose(1, 2).reshape(b, t, d)
        x = x + self.scale1 * self.proj(y)
        projected, gate = self.glu(self.norm2(x)).chunk(2, dim=-1)
        return x + self.scale2 * self.out(projected * F.silu(gate))


class MaskedForesight(nn.Module):
    """The MGF decoder and loss.

    Args:
        context_dim: width D of the encoder's tokens.
        num_images: future images per sample (one per camera).
        image_size: side of the future frames.
        patch: patch side.
        dim: decoder width.
        layers: decoder blocks.
        heads: decoder heads.
        mask_ratio: share of masked patches.
    """

    def __init__(
        self,
        context_dim: int,
        num_images: int,
        image_size: int,
        patch: int,
        dim: int = 192,
        layers: int = 6,
        heads: int = 8,
        mask_ratio: float = 0.75,
    ):
        super().__init__()
        self.patch, self.num_images = patch, num_images
        self.num_patches = (image_size // patch) ** 2
        self.num_visible = int(self.num_patches * (1.0 - mask_ratio))
        self.patch_embed = nn.Conv2d(3, dim, patch, patch)
        self.register_buffer("pos", sincos_2d(dim, image_size // patch)[None], persistent=False)
        self.mask_token = nn.Parameter(torch.empty(1, 1, dim))
        self.image_emb = nn.Parameter(torch.randn(1, num_images, 1, dim))  # MDT's ``ctx_dec_pe``
        self.context_proj = nn.Linear(context_dim, dim)
        self.blocks = nn.ModuleList(_VoltronBlock(dim, heads) for _ in range(layers))
        self.norm = nn.RMSNorm(dim, eps=1e-8)
        self.head = nn.Linear(dim, patch * patch * 3)
        for m in self.modules():
            if isinstance(m, (nn.Linear, nn.Conv2d)):
                nn.init.xavier_uniform_(m.weight.view(m.weight.shape[0], -1))
                nn.init.zeros_(m.bias)
        nn.init.normal_(self.mask_token, std=0.02)

    def forward(self, context: torch.Tensor, future: list[torch.Tensor]) -> torch.Tensor:
        """The MGF loss: context ``(B, Nc, D)``, ``num_images`` future images ``(B, 3, S, S)`` -> scalar."""
        if len(future) != self.num_images:
            raise ValueError(f"MGF expects {self.num_images} future images per sample, got {len(future)}")
        b = context.shape[0]
        keep = torch.rand(b, self.num_patches, device=context.device).argsort(dim=1)[:, : self.num_visible]
        masked = torch.ones(b, self.num_patches, dtype=torch.bool, device=context.device)
        masked.scatter_(1, keep, False)  # the same mask for every image of a sample
        tokens = []
        for i, image in enumerate(future):
            x = self.patch_embed(image).flatten(2).transpose(1, 2) + self.pos
            x = torch.where(masked[..., None], self.mask_token.to(x), x)
            tokens.append(x + self.pos + self.image_emb[:, i])
        x = torch.cat([self.context_proj(context), *tokens], dim=1)
        for block in self.blocks:
            x = block(x)
        pred = self.head(self.norm(x[:, context.shape[1] :])).float()
        pred = pred.view(b, self.num_images, self.num_patches, -1)
        losses = []
        for i, image in enumerate(future):
            per_patch = (pred[:, i] - patchify(image, self.patch)).pow(2).mean(-1)  # (B, P)
            losses.append((per_patch * masked).sum() / masked.sum())
        return torch.stack(losses).mean()
