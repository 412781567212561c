"""EDM (Karras et al. 2022) score-model pieces as MDT uses them: preconditioning, noise densities, DDIM.

The denoiser is ``D(x, sigma) = c_skip x + c_out F(c_in x, c_noise)`` with
``c_skip = sd^2 / (sigma^2 + sd^2)``, ``c_out = sigma sd / sqrt(sigma^2 + sd^2)``,
``c_in = 1 / sqrt(sigma^2 + sd^2)``, ``c_noise = ln(sigma) / 4``; training minimises the plain MSE of
``F`` against ``(a - c_skip x) / c_out`` (EDM's weighting ``1 / c_out^2`` of the denoising error).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch

__all__ = ["ddim_sample", "denoise", "edm_loss", "edm_scalings", "exponential_sigmas", "sample_log_logistic"]

NetworkFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
"""``F(c_in * x, c_noise)``: ``(B, Ta, Da)``, ``(B,)`` -> ``(B, Ta, Da)``."""


def edm_scalings(sigma: torch.Tensor, sigma_data: float) -> tuple[torch.Tensor, ...]:
    """``(c_skip, c_out, c_in, c_noise)`` for noise levels ``sigma`` (any shape, same shape out)."""
    var = sigma**2 + sigma_data**2
    return sigma_data**2 / var, sigma * sigma_data / var.sqrt(), 1.0 / var.sqrt(), sigma.log() / 4.0


def _expand(v: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    return v.view(-1, *([1] * (like.ndim - 1)))


def denoise(network: NetworkFn, x: torch.Tensor, sigma: torch.Tensor, sigma_data: float) -> torch.Tensor:
    """``D(x, sigma)``: the preconditioned denoiser, ``(B, Ta, Da)``; ``sigma`` ``(B,)``."""
    c_skip, c_out, c_in, c_noise = edm_scalings(sigma, sigma_data)
    return _expand(c_skip, x) * x + _expand(c_out, x) * network(_expand(c_in, x) * x, c_noise)


def edm_loss(
    network: NetworkFn, actions: torch.Tensor, sigma: torch.Tensor, noise: torch.Tensor, sigma_data: float
) -> torch.Tensor:
    """MDT's training loss: mean over ``(B, Ta, Da)`` of ``(F(c_in x) - (a - c_skip x) / c_out)^2``.

    Args:
        network: ``F``.
        actions: clean action chunks ``a`` ``(B, Ta, Da)``.
        sigma: noise levels ``(B,)``.
        noise: ``eps ~ N(0, I)`` like ``actions``; the noisy input is ``x = a + sigma eps``.
        sigma_data: EDM data standard deviation.
    """
    x = actions + _expand(sigma, actions) * noise
    c_skip, c_out, c_in, c_noise = edm_scalings(sigma, sigma_data)
    target = (actions - _expand(c_skip, x) * x) / _expand(c_out, x)
    return (network(_expand(c_in, x) * x, c_noise) - target).pow(2).mean()


def sample_log_logistic(
    n: int, loc: float, scale: float, lo: float, hi: float, generator: torch.Generator | None = None
) -> torch.Tensor:
    """``n`` training noise levels from a log-logistic density truncated to ``[lo, hi]`` (MDT's ``loglogistic``).

    ``u ~ U(cdf(lo), cdf(hi))`` with ``cdf(s) = sigmoid((ln s - loc) / scale)``, then
    ``sigma = exp(loc + scale * logit(u))``.
    """

    def cdf(s: float) -> float:
        return 1.0 / (1.0 + math.exp(-(math.log(s) - loc) / scale))

    u = torch.rand(n, generator=generator) * (cdf(hi) - cdf(lo)) + cdf(lo)
    return (loc + scale * torch.logit(u)).exp().clamp(lo, hi)


def exponential_sigmas(steps: int, sigma_min: float, sigma_max: float) -> torch.Tensor:
    """``steps`` levels log-linearly from ``sigma_max`` down to ``sigma_min``, then 0: ``(steps + 1,)``."""
    sigmas = torch.linspace(math.log(sigma_max), math.log(sigma_min), steps).exp()
    return torch.cat([sigmas, sigmas.new_zeros(1)])


def ddim_sample(network: NetworkFn, x: torch.Tensor, sigmas: torch.Tensor, sigma_data: float) -> torch.Tensor:
    """Deterministic DDIM on the EDM denoiser: ``x_{i+1} = (s_{i+1}/s_i) x_i + (1 - s_{i+1}/s_i) D(x_i, s_i)``.

    Args:
        network: ``F`` (see :data:`NetworkFn`).
        x: initial noise already scaled by ``sigmas[0]``, ``(B, Ta, Da)``.
        sigmas: decreasing levels ending in 0 (:func:`exponential_sigmas`); one network call each but the last.
        sigma_data: EDM data standard deviation.

    Returns:
        The denoised actions ``(B, Ta, Da)`` (the last step returns ``D(x, sigmas[-2])``).
    """
    for sigma, sigma_next in zip(sigmas[:-1], sigmas[1:], strict=True):
        denoised = denoise(network, x, sigma.expand(len(x)).to(x), sigma_data)
        ratio = (sigma_next / sigma).item()
        x = ratio * x + (1.0 - ratio) * denoised
    return x
