"""Roll agents out on the MuGIL suites: episode specs, worker processes or Ray, resumable runs.

## Evaluation protocol

* **Episodes.** For every suite and task, ``rollouts`` episodes (the paper: 20 per task);
  episode ``i`` loads the task's fixed LIBERO init state ``i mod 50`` (MDT's rollout), so every
  agent meets the same starting scenes. Each episode's ``reset`` seed derives from the run seed
  and the episode (``SeedSequence([seed, suite index, task_id, episode])``) and is recorded.
* **Settling.** After the init state is loaded, ``settle_steps`` open-gripper no-ops run inside
  ``reset`` (default 10, the OpenVLA/lerobot convention; the MDT/MoDE rollout uses 5). They are
  not counted.
* **Step limits.** Policy steps per episode: the suite's limit (Spatial 220, Object 280, Goal
  300, LIBERO-10 520, LIBERO-90 400), or one ``max_steps`` for every suite (MDT/MoDE: 520).
* **Success.** The task's BDDL goal holds at some policy step; the episode ends there. Stage
  flags (latched, any order) and the ordered stage depth are recorded at the end.
* **Language.** What the agent is conditioned on at each step: ``coarse`` (default) the task
  instruction; ``oracle-fine`` the env's fine instruction of the current stage
  (``info["instruction"]["fine"]``, privileged); ``oracle-both`` the coarse and that fine
  instruction together (``info["instruction"]["both"]``, the paper's "both" form); ``predicted``
  the fine instruction of the stage the agent's own stage head predicts. The head names one of S classes
  (``agent.predict_stage(obs, coarse) -> int`` in ``[0, agent.num_stage_classes)``); a task with
  K > S stages shares a class among several stages (the annotator's ``floor(j S / K)``), and the
  class is fed as the first stage of its range (``first_segment_of_class``), which needs only
  the task's K, no simulator state.
* **Randomness.** Python's, NumPy's and (when imported) torch's global generators are seeded
  with the episode seed before each episode, so sampling agents that use them repeat per
  episode whatever the worker schedule. Agents with their own generator (``RandomAgent``)
  continue its stream.

Whichever protocol ran is recorded in the result file's ``protocol`` and ``env`` fields.

## Execution

Episodes run in worker processes (``spawn`` or ``forkserver``: a GL context cannot cross a
``fork``), each building its own agent from a picklable :class:`AgentFactory` and its own env;
or on Ray actors (``ray_address="local"`` or a cluster address; ``ray`` is imported only
then); or in this process (``workers=0``). Every finished episode is appended to a journal
(``<results>/<run_id>.episodes.jsonl``, flushed and fsynced per line) by this process alone;
rerunning the same :class:`EvalSpec` resumes from it and never repeats an episode. The final
``<run_id>.json`` is written atomically and then the journal is removed; rerunning a finished
spec returns that file as it is (its commit, versions and times stay those of the run that made it).
"""

from benchmarks.evaluate.driver import MP_CONTEXTS, evaluate
from benchmarks.evaluate.journal import EpisodeJournal
from benchmarks.evaluate.runner import EpisodeRecorder, EpisodeRunner, RecorderFactory
from benchmarks.evaluate.spec import ENV_KWARGS, LANGUAGES, AgentFactory, EpisodeSpec, EvalSpec, episode_seed

__all__ = [
    "ENV_KWARGS",
    "LANGUAGES",
    "MP_CONTEXTS",
    "AgentFactory",
    "EpisodeJournal",
    "EpisodeRecorder",
    "EpisodeRunner",
    "EpisodeSpec",
    "EvalSpec",
    "RecorderFactory",
    "episode_seed",
    "evaluate",
]
