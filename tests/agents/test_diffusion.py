"""EDM preconditioning, noise densities and the DDIM sampler (agents.mdt.diffusion)."""

from __future__ import annotations

import math

import pytest
import torch

from agents.mdt.diffusion import (
    ddim_sample,
    denoise,
    edm_loss,
    edm_scalings,
    exponential_sigmas,
    sample_log_logistic,
)

SD = 0.5


def oracle(actions: torch.Tensor):
    """The ideal network F for known clean actions: D(x, sigma) then equals the actions exactly."""

    def network(x_in: torch.Tensor, c_noise: torch.Tensor) -> torch.Tensor:
        sigma = (4 * c_noise).exp()
        c_skip, c_out, c_in, _ = edm_scalings(sigma, SD)
        x = x_in / c_in.view(-1, 1, 1)
        return (actions - c_skip.view(-1, 1, 1) * x) / c_out.view(-1, 1, 1)

    return network


def test_preconditioning_identities():
    sigma = torch.logspace(-3, math.log10(80), 50, dtype=torch.float64)
    c_skip, c_out, c_in, c_noise = edm_scalings(sigma, SD)
    torch.testing.assert_close(c_in**2 * (sigma**2 + SD**2), torch.ones_like(sigma))  # unit-variance input
    torch.testing.assert_close((1 - c_skip) ** 2 * SD**2 + c_skip**2 * sigma**2, c_out**2)  # unit-variance target
    torch.testing.assert_close(c_skip, c_out**2 / sigma**2)
    torch.testing.assert_close(c_noise, sigma.log() / 4)
    assert c_skip[0] > 0.999 and c_out[0] < 1.1e-3  # D(x, sigma_min) ~ x
    assert c_skip[-1] < 1e-4 and abs(c_out[-1] - SD) < 1e-3  # D(x, sigma_max) ~ the network


def test_loss_is_the_edm_weighted_denoising_error():
    torch.manual_seed(0)
    actions, noise = torch.rand(6, 10, 7) * 2 - 1, torch.randn(6, 10, 7)
    sigma = torch.tensor([0.001, 0.01, 0.3, 1.0, 10.0, 80.0])
    weights = torch.randn(7, 7)

    def network(x_in, c_noise):
        return torch.tanh(x_in @ weights) + c_noise.view(-1, 1, 1)

    x = actions + sigma.view(-1, 1, 1) * noise
    _, c_out, _, _ = edm_scalings(sigma, SD)
    expected = ((denoise(network, x, sigma, SD) - actions) ** 2 / c_out.view(-1, 1, 1) ** 2).mean()
    torch.testing.assert_close(edm_loss(network, actions, sigma, noise, SD), expected, rtol=1e-4, atol=1e-6)
    assert edm_loss(oracle(actions), actions, sigma, noise, SD) < 1e-8


def test_ddim_with_the_ideal_network_recovers_the_actions():
    torch.manual_seed(1)
    actions = torch.rand(3, 10, 7) * 2 - 1
    sigmas = exponential_sigmas(10, 0.001, 80.0)
    out = ddim_sample(oracle(actions), torch.randn(3, 10, 7) * 80.0, sigmas, SD)
    torch.testing.assert_close(out, actions, atol=1e-4, rtol=0)


def test_exponential_schedule_is_mdts():
    expected = [80, 22.82, 6.51, 1.857, 0.530, 0.151, 0.0431, 0.0123, 0.0035, 0.001, 0.0]
    sigmas = exponential_sigmas(10, 0.001, 80.0)
    assert sigmas.shape == (11,)
    torch.testing.assert_close(sigmas, torch.tensor(expected), rtol=5e-3, atol=5e-5)


@pytest.mark.parametrize("lo,hi", [(0.001, 80.0), (0.2, 1.0)])
def test_training_density_is_a_truncated_log_logistic(lo, hi):
    sigma = sample_log_logistic(200_000, math.log(SD), 0.5, lo, hi, torch.Generator().manual_seed(0))
    assert sigma.min() >= lo and sigma.max() <= hi
    if (lo, hi) == (0.001, 80.0):  # the truncation removes ~1e-5 of the mass: the logistic's moments hold
        assert abs(sigma.median() - SD) < 0.01
        assert abs(sigma.log().std() - 0.5 * math.pi / math.sqrt(3)) < 0.01
    else:  # the median of the truncated density: cdf^-1 of the middle of [cdf(lo), cdf(hi)]
        cdf = lambda s: 1 / (1 + math.exp(-(math.log(s) - math.log(SD)) / 0.5))  # noqa: E731
        u = (cdf(lo) + cdf(hi)) / 2
        assert abs(sigma.median() - SD * math.exp(0.5 * math.log(u / (1 - u)))) < 0.01
