"""Scaled dot-product attention for the small sequences of MDT's transformers, fast in fp32 and in bf16.

PyTorch's CPU SDPA kernels are the fastest choice in fp32, but in bf16 their backward is slow on
short sequences (MGF's 66 tokens of 4 heads: 53 ms against 7 ms for the explicit matmuls on one
AVX-512 core, ``benchmarks/perf/results/train_speed.md``). :func:`attention` therefore computes
the same attention with two batched matmuls and a float32 softmax whenever its inputs are bf16
(under :func:`precision_context`), and calls SDPA otherwise.
"""

from __future__ import annotations

import contextlib

import torch
import torch.nn.functional as F

__all__ = ["PRECISIONS", "attention", "cpu_has_bf16", "precision_context"]

PRECISIONS = ("fp32", "bf16")
"""Training and inference precisions: ``fp32``, or ``bf16`` autocast (matmuls and convolutions in bf16;
weights, optimiser state, normalisations, softmax and losses in float32)."""


def cpu_has_bf16() -> bool:
    """Whether this CPU computes bf16 dot products natively (``avx512_bf16`` or ``amx_bf16``); else oneDNN emulates."""
    from pathlib import Path

    cpuinfo = Path("/proc/cpuinfo")
    flags = cpuinfo.read_text().split() if cpuinfo.exists() else []
    return "avx512_bf16" in flags or "amx_bf16" in flags


def precision_context(precision: str, device: torch.device | str = "cpu") -> contextlib.AbstractContextManager:
    """The autocast context of ``precision`` on ``device`` (a no-op for ``fp32``)."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {list(PRECISIONS)}, got {precision!r}")
    device_type = torch.device(device).type
    return torch.autocast(device_type, dtype=torch.bfloat16, enabled=precision == "bf16")


def attention(
    q: torch.Tensor, k: torch.Tensor, v: torch.Tensor, dropout_p: float = 0.0, causal: bool = False
) -> torch.Tensor:
    """``softmax(q k^T / sqrt(d) + mask) v`` over ``(B, H, T, d)`` inputs; ``causal`` is SDPA's top-left mask.

    Dropout (``dropout_p``) acts on the attention probabilities, as in SDPA.
    """
    if q.dtype != torch.bfloat16:
        return F.scaled_dot_product_attention(q, k, v, dropout_p=dropout_p, is_causal=causal)
    scores = (q @ k.transpose(-1, -2)).float() * q.shape[-1] ** -0.5
    if causal:  # query i sees keys 0..i (SDPA's is_causal: the top-left triangle)
        keep = torch.ones(q.shape[-2], k.shape[-2], dtype=torch.bool, device=q.device).tril()
        scores = scores.masked_fill(~keep, float("-inf"))
    probs = scores.softmax(dim=-1)
    if dropout_p > 0:
        probs = F.dropout(probs, dropout_p)
    return probs.to(v.dtype) @ v
