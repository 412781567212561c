"""``python -m benchmarks.run``: demos -> annotation -> training -> evaluation -> leaderboard.

Not built yet (issue 8): the command says what it will do and exits non-zero rather than
pretend to produce a leaderboard row.
"""

from __future__ import annotations

import argparse
import sys

PIPELINE = (
    "generate scripted-expert demonstrations (mugil_envs.demos)",
    "annotate them with fine instructions and stage labels (mugil_envs.annotate)",
    "train the agent (agents.train)",
    "evaluate it on the suite's tasks and fixed init states (benchmarks.evaluate)",
    "write leaderboard/results/*.json and regenerate leaderboard/README.md",
)


def main(argv: list[str] | None = None) -> int:
    """Parse the CLI, print the planned pipeline and fail clearly: the runner is not built yet."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.run", description=__doc__.splitlines()[0])
    parser.add_argument("--agent", default="mugil", help="mugil | mdt | scripted | random | sb3:PATH")
    parser.add_argument("--suite", default="LIBERO-Object")
    parser.add_argument("--preset", default="quick", choices=("smoke", "quick", "paper"))
    args = parser.parse_args(argv)
    print(f"benchmarks.run --agent {args.agent} --suite {args.suite} --preset {args.preset} will:")
    for i, step in enumerate(PIPELINE, 1):
        print(f"  {i}. {step}")
    print(
        "error: the benchmark runner is not implemented yet (issue 8); nothing was run.\n"
        "The environments work today: import mugil_envs; gymnasium.make('MuGIL/LIBERO-10').",
        file=sys.stderr,
    )
    return 2


if __name__ == "__main__":
    sys.exit(main())
