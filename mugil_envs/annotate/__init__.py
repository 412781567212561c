"""Fine-grained language annotation of LIBERO-layout demonstrations (paper Sec. III-B, Fig. 2).

Pipeline: keyframe candidates from robot state (:mod:`~mugil_envs.annotate.keyframes`, the
ARM/PerAct/HDP heuristic plus two robot-state cues) -> one fine instruction per candidate
segment (:mod:`~mugil_envs.annotate.generator`: the offline ``template`` generator aligns the
task's BDDL stage plan, ``openai`` asks a chat endpoint) -> neighbours with equal instructions
merged -> per-step labels (:mod:`~mugil_envs.annotate.assign`) in a copy of the file
(:mod:`~mugil_envs.annotate.pipeline`) -> optional human review (:mod:`~mugil_envs.annotate.review`)
-> quality against the expert's ground truth (:mod:`~mugil_envs.annotate.score`).

``python -m mugil_envs.annotate --in DIR --out DIR [--generator template|openai] [--review-dir DIR]``,
``python -m mugil_envs.annotate --accept FILE``, ``python -m mugil_envs.annotate score --in DIR``.

Output contract (what the dataset and agents read). The annotated copy keeps the whole LIBERO
layout; each ``data/demo_i/mugil/`` group (created for official files) gains:

* ``keyframes`` int32 (K,): segment ends ``w_j``, strictly increasing, the last ``T-1``;
  segment ``j`` covers the steps ``(w_{j-1}, w_j]`` (segment 0 starts at step 0);
* ``segment`` int16 (T,): the segment index ``j`` of each step, so ``l(t) = l_j``;
* ``stage_label`` int16 (T,): the S-way class of the subtask-aware loss, in ``[0, S)``:
  ``j`` when ``K <= S``, else ``floor(j * S / K)``;
* attrs ``fine_instructions`` (JSON list of K semantic instructions), ``num_stage_classes``
  (S), ``annotation_generator`` (``"template"``, ``"openai"`` or ``"reviewed"``),
  ``annotation_version`` (int).

Existing datasets of the group (ours: ``stage``, ``tracker_stage``, ``primitive``) are left
untouched. The file attr ``data.attrs["mugil_annotation"]`` is JSON ``{generator,
thresholds, S, source, version}`` (plus ``model`` for ``openai`` and ``reviewed`` after
``--accept``). The non-semantic instruction of segment ``j`` is
``mugil_envs.tasks.instructions.non_semantic_instruction(task.index, j)`` and "both" is
``both_instruction(coarse, fine)``; consumers compute those.
"""

from mugil_envs.annotate.assign import first_segment_of_class, merge_segments, segment_index, stage_labels
from mugil_envs.annotate.factory import make_generator
from mugil_envs.annotate.generator import InstructionGenerator, SegmentRequest
from mugil_envs.annotate.keyframes import KeyframeParams, Kinematics, detect_keyframes, keypoint_discovery
from mugil_envs.annotate.pipeline import Annotation, accept_review, annotate_demo, annotate_dir, annotate_file
from mugil_envs.annotate.score import score_dir

__all__ = [
    "Annotation",
    "InstructionGenerator",
    "KeyframeParams",
    "Kinematics",
    "SegmentRequest",
    "accept_review",
    "annotate_demo",
    "annotate_dir",
    "annotate_file",
    "detect_keyframes",
    "keypoint_discovery",
    "make_generator",
    "merge_segments",
    "score_dir",
    "segment_index",
    "stage_labels",
    "first_segment_of_class",
]
