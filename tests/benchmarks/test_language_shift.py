"""What a reworded LIBERO-PRO variant changes: the instruction's place in the encoder's space, and the scenes."""

from __future__ import annotations

import pytest

from agents.language import get_encoder
from benchmarks.language_shift import report, task_shifts, training_strings
from mugil_envs.tasks.suites import paired_with_base, suite_tasks


@pytest.fixture(scope="module")
def encoder():
    return get_encoder("minilm")


def test_a_reworded_variant_is_measured_task_by_task_against_its_base(encoder):
    shifts = task_shifts("LIBERO-Object-lan", encoder)
    base = suite_tasks("LIBERO-Object")
    assert [s.task_id for s in shifts] == list(range(10))
    for s in shifts:
        assert s.base_instruction == base[s.task_id].language != s.instruction
        assert -1.0 <= s.cosine < 0.999  # reworded: not the same sentence
        assert s.nearest_cosine >= s.cosine - 1e-6  # the nearest training string is at least as near as its own
        assert s.num_init_states == 50 and s.same_init_states == 0 and 0 < s.init_shift < 0.1  # LIBERO-PRO redraws
    labels = {label for label, _ in training_strings("LIBERO-Object")}
    assert {s.nearest.replace("own ", f"task {s.task_id} ", 1) for s in shifts} <= labels
    table = report(shifts, "minilm")
    assert "| `LIBERO-Object-lan` | 10 |" in table and table.count("| `LIBERO-Object-lan` |") == 11


def test_variants_with_the_base_instructions_or_other_tasks_have_nothing_to_measure(encoder):
    assert task_shifts("LIBERO-Object-swap", encoder) == []  # same words, positions swapped
    assert not paired_with_base("LIBERO-Object-with_mug")  # another scene, its tasks in another order
    assert task_shifts("LIBERO-Object-with_mug", encoder) == []
