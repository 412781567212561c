"""MDT / MuGIL networks and losses: sizes, parity details, learning on tiny data (agents.mdt, agents.mugil)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from agents.attention import PRECISIONS, attention
from agents.checkpoint import agent_payload, load_agent, load_checkpoint, save_checkpoint
from agents.data import DemoDataset
from agents.language import ENCODER_DIMS, build_vocabulary
from agents.mdt.config import MDTConfig
from agents.mdt.policy import MDTAgent, MDTPolicy
from agents.mugil.config import MuGILConfig
from agents.mugil.policy import MuGILPolicy
from agents.normalizer import Normalizer
from agents.optim import tri_stage_factor
from agents.train import PAPER_PARAMETERS
from agents.vision import CLIP_MEAN, CLIP_STD, ResNet18GN, prepare_images, random_shift

TINY_STATE = {
    "obs_mode": "state",
    "mgf_weight": 0.0,
    "latent_dim": 64,
    "n_heads": 4,
    "n_enc_layers": 1,
    "n_dec_layers": 2,
    "state_hidden": 64,
    "attn_pdrop": 0.0,
    "resid_pdrop": 0.0,
    "mlp_pdrop": 0.0,
}


def test_resnet18_groupnorm_has_torchvisions_size():
    net = ResNet18GN(out_dim=512)
    trunk = sum(p.numel() for n, p in net.named_parameters() if not n.startswith("proj"))
    assert trunk == 11_176_512  # torchvision resnet18 without fc (GroupNorm and BatchNorm have equal affine sizes)
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in net.modules())
    assert net(torch.randn(2, 3, 64, 64)).shape == (2, 512)


def test_paper_preset_has_the_papers_parameter_count():
    config = MDTConfig.preset("paper")
    assert (config.latent_dim, config.n_enc_layers, config.n_dec_layers, config.n_heads, config.chunk) == (
        512,
        4,
        6,
        8,
        10,
    )
    assert (config.lr, config.betas, config.weight_decay, config.batch_size, config.epochs) == (
        1e-4,
        (0.9, 0.9),
        0.05,
        64,
        50,
    )  # noqa: E501
    assert config.cameras == ("agentview",)  # the paper's experiments: the static camera only
    static = MuGILPolicy(MuGILConfig.preset("paper"), ENCODER_DIMS["clip"], num_stage_classes=4).num_parameters()
    two = MuGILPolicy(MuGILConfig.preset("paper-2cam"), ENCODER_DIMS["clip"], num_stage_classes=4).num_parameters()
    print(f"paper preset: {static:,} trainable parameters; paper-2cam: {two:,} (Table I: 78.3 M)")
    assert abs(two - PAPER_PARAMETERS) / PAPER_PARAMETERS < 0.01
    # Table I's count is MDT's two-camera network, 78,301,320 by the verified shapes (mdt_spec.md). Ours lacks
    # only what MDT builds and never uses: proprio_emb (534,016) and 9 of its 11 pos_emb rows (9 x 512)
    mdt = MDTPolicy(MDTConfig.preset("paper-2cam"), ENCODER_DIMS["clip"]).num_parameters()
    assert mdt + 534_016 + 9 * 512 == 78_301_320 and two - mdt == 512 * 4 + 4  # MuGIL adds its stage head
    wrist = ResNet18GN(out_dim=512)  # the second camera: its ResNet, its token projection, its MGF image embedding
    extra = sum(p.numel() for p in wrist.parameters()) + 512 * 512 + 512 + config.mgf_dim
    assert two - static == extra


def test_random_shift_translates_by_whole_pixels():
    images = torch.rand(4, 3, 12, 12)
    assert torch.equal(random_shift(images, 0), images)
    torch.manual_seed(0)
    shifted = random_shift(images, 2)
    padded = torch.nn.functional.pad(images, (2, 2, 2, 2), mode="replicate")
    for i in range(4):
        crops = [padded[i, :, y : y + 12, x : x + 12] for y in range(5) for x in range(5)]
        assert any(torch.equal(shifted[i], c) for c in crops)
    normalised = prepare_images(torch.full((1, 8, 8, 3), 255, dtype=torch.uint8), size=4)
    torch.testing.assert_close(
        normalised[0, :, 0, 0],
        (1 - torch.tensor([0.4815, 0.4578, 0.4082])) / torch.tensor([0.2686, 0.2613, 0.2758]),
        atol=1e-3,
        rtol=0,
    )  # noqa: E501


def test_cross_attention_is_top_left_causal_unless_configured_otherwise():
    policy = MDTPolicy(MDTConfig.preset("smoke"), lang_dim=8).eval()
    t = policy.transformer
    context = torch.randn(1, 3, 64)
    x, c_noise = torch.randn(1, 10, 7), torch.tensor([0.3])
    base = t.decode(x, c_noise, context)
    changed = context.clone()
    changed[:, 2] += 1.0  # the gripper token
    out = t.decode(x, c_noise, changed)
    torch.testing.assert_close(out[:, :2], base[:, :2])  # actions 0, 1 see context tokens 0..i only (MDT's quirk)
    assert not torch.allclose(out[:, 2:], base[:, 2:])
    torch.manual_seed(0)
    full = MDTPolicy(MDTConfig.preset("smoke", causal_cross_attention=False), lang_dim=8).eval().transformer
    assert not torch.allclose(full.decode(x, c_noise, changed)[:, 0], full.decode(x, c_noise, context)[:, 0])


def test_the_encoder_runs_once_for_every_noise_level_of_a_sample():
    """The context is sigma-free: DDIM's 10 decoder passes (sigma 80 .. 0.001) share one encoder pass."""
    policy = MDTPolicy(MDTConfig.preset("smoke", **TINY_STATE), lang_dim=8).eval()
    policy.normalizer.fit({"proprio": np.zeros((2, 16)), "state": np.zeros((2, 78))})
    encoder_calls, noise_levels = [], []
    policy.transformer.encoder_ln.register_forward_hook(lambda *_: encoder_calls.append(1))
    policy.transformer.sigma_emb.register_forward_hook(lambda m, args, out: noise_levels.append(float(args[0][0])))
    batch = {"proprio": torch.zeros(1, 16), "state": torch.zeros(1, 78)}
    policy.sample(batch, torch.randn(1, 8))
    assert len(encoder_calls) == 1 and len(set(noise_levels)) == policy.config.sampling_steps == 10
    context = policy.encode(policy.obs_encoder(policy.observation_inputs(batch)), torch.randn(1, 8))
    x = torch.randn(1, 10, 7)
    low, high = (policy.transformer.decode(x, torch.tensor([c]), context) for c in (noise_levels[-1], noise_levels[0]))
    assert not torch.allclose(low, high)  # the decoder does depend on sigma


def test_normalizer_round_trip():
    norm = Normalizer({"state": 3})
    data = np.array([[0.0, 1.0, 5.0], [2.0, 1.0, 7.0], [4.0, 1.0, 9.0]])
    norm.fit({"state": data})
    x = torch.tensor(data, dtype=torch.float32)
    torch.testing.assert_close(norm.unnormalize("state", norm.normalize("state", x)), x)
    assert norm.normalize("state", x)[:, 1].abs().max() == 0  # constant feature: std floored, value centred
    restored = Normalizer({"state": 3})
    restored.load_state_dict(norm.state_dict())
    torch.testing.assert_close(restored.normalize("state", x), norm.normalize("state", x))


def _state_policy(annotated_demos, language_cache, cls=MDTPolicy, **overrides):
    config = cls.config_class.preset("smoke", **{**TINY_STATE, **overrides})
    dataset = DemoDataset(annotated_demos, seed=0, **cls.dataset_kwargs(config))
    vocabulary = build_vocabulary(dataset.texts, config.language_encoder, language_cache)
    dataset.set_vocabulary(vocabulary)
    torch.manual_seed(0)
    policy = cls(config, **cls.policy_kwargs(dataset, vocabulary))
    policy.normalizer.fit(dataset.low_dim)
    return policy, dataset, vocabulary


def test_a_tiny_dataset_is_overfitted(annotated_demos, language_cache):
    policy, dataset, _ = _state_policy(annotated_demos, language_cache, cla_weight=0.1)
    batch = dataset.__getitems__(list(range(0, len(dataset), len(dataset) // 16))[:16])
    optimizer = torch.optim.AdamW(policy.parameters(), lr=3e-3)
    steps = 500
    schedule = torch.optim.lr_scheduler.LambdaLR(
        optimizer, lambda s: tri_stage_factor(s, steps, (0.05, 0.25, 0.7), 0.1, 1e-3)
    )

    def loss_terms() -> dict[str, float]:
        policy.eval()
        torch.manual_seed(123)  # the same noise levels and noise before and after
        with torch.no_grad():
            return policy.compute_loss(batch)[1]

    before = loss_terms()
    policy.train()
    for _ in range(steps):
        loss, _ = policy.compute_loss(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        schedule.step()
    after = loss_terms()
    assert after["loss"] < before["loss"] / 10, f"loss {before} -> {after}"


def test_sal_head_beats_chance_on_a_toy(annotated_demos, language_cache):
    """The stage is a function of the (privileged) state; SAL's head must learn it from the pooled latents."""
    policy, dataset, _ = _state_policy(annotated_demos, language_cache, cls=MuGILPolicy, lr=1e-3, cla_weight=0.0)
    g = torch.Generator().manual_seed(0)
    n = 768
    state = torch.zeros(n, 78)  # like the env's zero-padded state: one object's pose
    state[:, :7] = torch.randn(n, 7, generator=g)
    stage = torch.bucketize(state[:, 0].contiguous(), torch.tensor([-0.67, 0.0, 0.67]))  # 4 equally likely classes
    toy = {
        "proprio": torch.randn(n, 16, generator=g),
        "state": state,
        "stage": stage,
        "action": torch.randn(n, 10, 7, generator=g).clamp(-1, 1),
        "language": dataset.embeddings[torch.zeros(n, dtype=torch.long)],
    }
    policy.normalizer.fit({"proprio": np.zeros((2, 16)), "state": np.zeros((2, 78))})  # identity: toy is standardised
    optimizer = torch.optim.AdamW(policy.parameters(), lr=1e-3)
    policy.train()
    for _ in range(300):
        rows = torch.randint(512, (64,), generator=g)
        loss, metrics = policy.compute_loss({k: v[rows] for k, v in toy.items()})
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    policy.eval()
    held_out = {k: v[512:] for k, v in toy.items()}
    with torch.no_grad():
        features = policy.obs_encoder(policy.observation_inputs(held_out))
        predicted = policy.stage_logits(policy.encode(features, held_out["language"])).argmax(-1)
    accuracy = (predicted == held_out["stage"]).float().mean().item()
    print(f"held-out stage accuracy {accuracy:.2f}")
    assert "sal" in metrics and accuracy > 0.5, f"held-out stage accuracy {accuracy:.2f} (chance 0.25)"


def test_checkpoint_round_trip_gives_identical_actions(annotated_demos, language_cache, tmp_path):
    policy, dataset, vocabulary = _state_policy(annotated_demos, language_cache, cls=MuGILPolicy)
    env_kwargs = {"obs_mode": "state", "render_quality": "fast"}
    obs = {k: v.numpy() for k, v in dataset[40].items() if k in ("proprio", "state")}
    text = dataset.texts[1]
    before = MDTAgent(policy, vocabulary, env_kwargs, seed=7).predict_action_chunk(obs, text)
    save_checkpoint(tmp_path / "c.pt", agent_payload(policy, vocabulary, env_kwargs, "smoke"))
    agent = load_agent(tmp_path / "c.pt", expect="mugil", seed=7)
    assert agent.name == "mugil" and agent.env_kwargs == env_kwargs
    assert agent.predict_stage(obs, text) in range(4)  # the SAL head's class, for the evaluator's "predicted" mode
    np.testing.assert_array_equal(agent.predict_action_chunk(obs, text), before)
    other_seed = load_agent(tmp_path / "c.pt", seed=8).predict_action_chunk(obs, text)
    assert before.shape == (10, 7) and not np.array_equal(other_seed, before)
    with pytest.raises(ValueError, match="expected a 'mdt' checkpoint"):
        load_agent(tmp_path / "c.pt", expect="mdt")
    with pytest.raises(ValueError, match="observation lacks"):
        agent.select_action({"proprio": obs["proprio"]}, text)


def test_mugil_without_its_additions_trains_exactly_as_mdt(annotated_demos, language_cache, tmp_path):
    """MuGIL with ratios 1 : 0 : 0 and SAL off is MDT: same network, same data, same seed, the same loss curve."""
    from agents.train import train

    tiny = {**TINY_STATE, "epochs": 1, "steps_per_epoch": 12, "batch_size": 8}
    curves = {}
    for agent, extra in (("mdt", {}), ("mugil", {"language_ratios": (1.0, 0.0, 0.0), "sal_weight": 0.0})):
        out = tmp_path / agent
        train(
            agent,
            annotated_demos,
            out,
            preset="smoke",
            overrides={**tiny, **extra},
            cache_dir=language_cache,
            log_every=1,
            progress=False,
        )
        curves[agent] = [
            (row["step"], row["loss"], row["diffusion"], row["cla"])
            for row in load_checkpoint(out / "checkpoint.pt")["history"]
        ]
    assert len(curves["mdt"]) == 12
    np.testing.assert_allclose(np.array(curves["mugil"]), np.array(curves["mdt"]), rtol=1e-5)


def test_shifting_uint8_frames_gives_the_float_pad_and_crop_exactly():
    """``prepare_images`` shifts the uint8 frames (a quarter of the bytes) with the float path's very draws."""
    frames = torch.randint(0, 256, (6, 16, 16, 3), dtype=torch.uint8)
    torch.manual_seed(7)
    ours = prepare_images(frames, 16, shift_pad=3)
    torch.manual_seed(7)
    reference = random_shift(frames.permute(0, 3, 1, 2).float() / 255.0, 3)
    mean, std = torch.tensor(CLIP_MEAN).view(1, 3, 1, 1), torch.tensor(CLIP_STD).view(1, 3, 1, 1)
    assert torch.equal(ours, (reference - mean) / std)
    torch.manual_seed(8)
    assert not torch.equal(prepare_images(frames, 16, shift_pad=3), ours)  # other draws shift elsewhere


@pytest.mark.parametrize("causal", [False, True])
def test_bf16_attention_is_sdpas_attention(causal):
    q, k, v = torch.randn(2, 4, 10, 16), torch.randn(2, 4, 3, 16), torch.randn(2, 4, 3, 16)
    if not causal:
        k, v = torch.randn(2, 4, 66, 16), torch.randn(2, 4, 66, 16)
    exact = torch.nn.functional.scaled_dot_product_attention(q, k, v, is_causal=causal)
    assert torch.equal(attention(q, k, v, causal=causal), exact)  # fp32: SDPA itself
    ours = attention(q.bfloat16(), k.bfloat16(), v.bfloat16(), causal=causal).float()
    torch.testing.assert_close(ours, exact, atol=0.03, rtol=0.03)  # bf16: matmuls and a float32 softmax
    probs = attention(
        torch.ones(1, 1, 4, 8, dtype=torch.bfloat16),
        torch.ones(1, 1, 4, 8, dtype=torch.bfloat16),
        torch.eye(4, 8, dtype=torch.bfloat16)[None, None],
        dropout_p=0.0,
        causal=True,
    )
    torch.testing.assert_close(probs[0, 0, :, :4].float().tril(), probs[0, 0, :, :4].float())  # no key after the query


def test_bf16_training_loss_and_gradients_follow_fp32(annotated_demos, language_cache):
    """The same weights and batch: bf16 autocast changes the losses by under 2% and keeps the gradients' direction."""
    results = {}
    for precision in PRECISIONS:
        config = MuGILConfig.preset("smoke", precision=precision)
        dataset = DemoDataset(annotated_demos, **MuGILPolicy.dataset_kwargs(config))
        vocabulary = build_vocabulary(dataset.texts, config.language_encoder, language_cache)
        dataset.set_vocabulary(vocabulary)
        torch.manual_seed(0)
        policy = MuGILPolicy(config, **MuGILPolicy.policy_kwargs(dataset, vocabulary)).train()
        batch = dataset.__getitems__(list(range(0, len(dataset), len(dataset) // 16))[:16])
        torch.manual_seed(1)
        loss, terms = policy.compute_loss(batch)
        loss.backward()
        grad = torch.cat([p.grad.flatten() for p in policy.parameters() if p.grad is not None])
        results[precision] = terms, grad
    (fp32, g32), (bf16, g16) = results["fp32"], results["bf16"]
    for name in ("diffusion", "mgf", "cla", "sal"):
        assert abs(bf16[name] - fp32[name]) < 0.02 * abs(fp32[name]), (name, fp32[name], bf16[name])
    assert torch.nn.functional.cosine_similarity(g16, g32, dim=0) > 0.98
    with pytest.raises(ValueError, match="precision must be one of \\['fp32', 'bf16'\\], got 'fp16'"):
        MDTConfig.preset("smoke", precision="fp16")


def test_an_epoch_of_zero_steps_is_one_pass_over_the_data():
    config = MDTConfig.preset("smoke", steps_per_epoch=0, epochs=50, batch_size=64)
    assert config.max_steps == 0 and config.for_data(24_800).steps_per_epoch == 387  # 24800 // 64
    assert config.for_data(24_800).max_steps == 50 * 387
    assert MDTConfig.preset("smoke").for_data(10).steps_per_epoch == 40  # a fixed epoch stays as it is
    with pytest.raises(ValueError, match="one pass over 10 samples cannot fill a batch of 64"):
        config.for_data(10)
    with pytest.raises(ValueError, match="steps_per_epoch must be >= 1, or 0 for one pass"):
        MDTConfig.preset("smoke", steps_per_epoch=-1)


def test_a_batched_chunk_is_what_each_episode_gets_alone(annotated_demos, language_cache):
    """``predict_action_chunks``: one pass over several episodes' observations, each with its own noise stream."""
    config = MDTConfig.preset("smoke")
    dataset = DemoDataset(annotated_demos, **MDTPolicy.dataset_kwargs(config))
    vocabulary = build_vocabulary(dataset.texts, config.language_encoder, language_cache)
    torch.manual_seed(0)
    agent = MDTAgent(MDTPolicy(config, vocabulary.dim), vocabulary, {})
    keys = ("agentview_rgb", "eye_in_hand_rgb")
    observations = [{k: dataset[i][k].numpy() for k in keys} for i in (0, 40, 80)]
    alone = []
    for seed, obs in zip((11, 12, 13), observations, strict=True):
        torch.manual_seed(seed)  # the evaluator seeds torch's global generator per episode
        alone.append(agent.predict_action_chunk(obs, dataset.texts[0]))
    generators = [torch.Generator().manual_seed(seed) for seed in (11, 12, 13)]
    batched = agent.predict_action_chunks(observations, [dataset.texts[0]] * 3, generators)
    np.testing.assert_allclose(batched, np.stack(alone), atol=1e-5, rtol=0)
    assert not np.allclose(batched[0], batched[1])  # other observations and noise, other chunks
    with pytest.raises(ValueError, match="need as many observations, languages and generators"):
        agent.predict_action_chunks(observations, [dataset.texts[0]], generators)
