"""Frozen text encoders and the on-disk embedding cache (agents.language)."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
import torch

import agents.language as language
from agents.language import ENCODERS, LanguageEncoderUnavailable, Vocabulary, build_vocabulary

TEXTS = [
    "pick up the black bowl and place it on the plate",
    "move the gripper towards the black bowl",
    "Task 1. Step 2",
]


def test_minilm_embeds_offline_and_the_cache_answers_without_the_encoder(tmp_path, monkeypatch):
    language_cache = tmp_path  # its own cache: the shared one holds other tests' entries
    vocabulary = build_vocabulary(TEXTS, "minilm", language_cache)
    emb = vocabulary.embeddings.numpy()
    assert emb.shape == (3, 384) and emb.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(emb, axis=1), 1.0, atol=1e-5)  # MiniLM's normalised embeddings
    similarity = emb @ emb.T
    assert similarity[0, 1] > similarity[0, 2]  # two sentences about the black bowl are closer than "Task 1. Step 2"
    assert len(list(language_cache.glob("minilm-*.npz"))) == 1

    def no_encoder(name):
        raise AssertionError("the cache should have answered")

    monkeypatch.setattr(language, "get_encoder", no_encoder)
    cached = build_vocabulary(TEXTS, "minilm", language_cache)
    assert cached.texts == TEXTS
    torch.testing.assert_close(cached.embeddings, vocabulary.embeddings)
    with pytest.raises(AssertionError, match="cache"):  # other texts, other cache key
        build_vocabulary(TEXTS[:2], "minilm", language_cache)


def test_lookup_embeds_an_unseen_instruction_once(language_cache):
    vocabulary = build_vocabulary(TEXTS[:2], "minilm", language_cache)
    assert vocabulary.index(TEXTS[1]) == 1
    with pytest.raises(KeyError, match="not in the vocabulary"):
        vocabulary.index(TEXTS[2])
    row = vocabulary.lookup(TEXTS[2])
    assert vocabulary.texts[-1] == TEXTS[2] and vocabulary.embeddings.shape == (3, 384)
    torch.testing.assert_close(row, build_vocabulary(TEXTS, "minilm", language_cache).embeddings[2], atol=1e-5, rtol=0)
    restored = Vocabulary.from_state_dict(vocabulary.state_dict())
    assert restored.texts == vocabulary.texts and restored.index(TEXTS[2]) == 2


def test_clip_fails_clearly_without_open_clip():
    if importlib.util.find_spec("open_clip") is not None:
        pytest.skip("open_clip is installed here; this checks the message where it is not")
    with pytest.raises(LanguageEncoderUnavailable, match="open_clip.*minilm"):
        ENCODERS["clip"]()


def test_unknown_encoder_is_a_value_error(language_cache):
    with pytest.raises(ValueError, match="minilm"):
        build_vocabulary(TEXTS, "bert", language_cache)
