"""Image fidelity of ``render_quality="fast"`` against ``"full"``: PSNR and SSIM on all 40 tasks.

``python -m benchmarks.perf.fidelity [--suite eval] [--size 128]`` steps a full-quality and a
fast-quality scene of each task with the same seeded random actions (physics is identical,
only the meshes drawn differ) and compares their agentview frames at the start (after settling),
after 40 and after 80 steps. Prints one row per task and the distribution.
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.ndimage import gaussian_filter

import mugil_envs  # noqa: F401  (sets MUJOCO_GL before robosuite is imported)
from mugil_envs.tasks.suites import EVAL_SUITES, check_suite, suite_tasks

CHECKPOINTS = (0, 40, 80)
"""Steps after settling at which frames are compared."""


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """Peak signal-to-noise ratio (dB) of two uint8 images; inf when identical."""
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return float("inf") if mse == 0 else 10 * np.log10(255.0**2 / mse)


def ssim(a: np.ndarray, b: np.ndarray) -> float:
    """Mean structural similarity of two uint8 (H, W, 3) images (Gaussian window, sigma 1.5)."""
    x, y = a.astype(np.float64) / 255, b.astype(np.float64) / 255
    c1, c2 = 0.01**2, 0.03**2

    def blur(z: np.ndarray) -> np.ndarray:
        return gaussian_filter(z, sigma=(1.5, 1.5, 0), truncate=3.5)

    mx, my = blur(x), blur(y)
    vx, vy, cov = blur(x * x) - mx**2, blur(y * y) - my**2, blur(x * y) - mx * my
    value = ((2 * mx * my + c1) * (2 * cov + c2)) / ((mx**2 + my**2 + c1) * (vx + vy + c2))
    return float(value.mean())


def compare_task(task, size: int = 128, seed: int = 0) -> list[tuple[float, float]]:
    """(PSNR, SSIM) of fast against full at each of :data:`CHECKPOINTS` for one task."""
    from mugil_envs.sim.scene import LiberoScene

    scenes = [LiberoScene(task, render_quality=q) for q in ("full", "fast")]
    try:
        for scene in scenes:
            scene.reset(init_state=0, placement_seed=seed)
            for _ in range(10):
                scene.step(np.array([0, 0, 0, 0, 0, 0, -1.0]))
        actions = np.random.default_rng(seed).uniform(-1, 1, (CHECKPOINTS[-1], 7))
        scores, done = [], 0
        for checkpoint in CHECKPOINTS:
            for action in actions[done:checkpoint]:
                for scene in scenes:
                    scene.step(action)
            done = checkpoint
            full, fast = (scene.render(("agentview",), size)["agentview"] for scene in scenes)
            scores.append((psnr(full, fast), ssim(full, fast)))
        return scores
    finally:
        for scene in scenes:
            scene.close()


def main(argv: list[str] | None = None) -> None:
    """Compare every task of ``--suite`` and print the per-task and distribution tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="eval", help="a suite name, or 'eval' for the four evaluation suites")
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--write", action="store_true", help="also write benchmarks/perf/results/fidelity.md")
    args = parser.parse_args(argv)
    suites = EVAL_SUITES if args.suite == "eval" else (args.suite,)
    from tqdm import tqdm

    tasks = [t for s in suites for t in suite_tasks(check_suite(s))]
    rows = ["| suite | task | PSNR dB start / 40 / 80 | SSIM start / 40 / 80 |", "|---|---|---|---|"]
    print("\n".join(rows))
    psnrs, ssims = [], []
    for task in tqdm(tasks, desc="tasks", leave=False):
        scores = compare_task(task, args.size)
        psnrs += [p for p, _ in scores]
        ssims += [s for _, s in scores]
        p = " / ".join(f"{p:.1f}" for p, _ in scores)
        s = " / ".join(f"{s:.3f}" for _, s in scores)
        rows.append(f"| {task.suite} | {task.index} | {p} | {s} |")
        tqdm.write(rows[-1])
    below = sum(1 for t in range(len(tasks)) if min(psnrs[3 * t : 3 * t + 3]) < 30)
    q = np.percentile(psnrs, [0, 10, 50, 90, 100])
    summary = (
        f"PSNR over {len(psnrs)} frames: min {q[0]:.1f}, p10 {q[1]:.1f}, median {q[2]:.1f}, "
        f"p90 {q[3]:.1f}, max {q[4]:.1f} dB; SSIM min {min(ssims):.3f}, median {np.median(ssims):.3f}; "
        f"tasks with a frame under 30 dB: {below}/{len(tasks)}"
    )
    print("\n" + summary)
    if args.write:
        from benchmarks.perf.report import write_report

        body = "Full and fast scenes stepped with the same seeded random actions, agentview " \
            f"{args.size}², compared after settling and after 40 and 80 steps.\n\n{summary}\n\n" + "\n".join(rows)
        write_report("fidelity", "Fast-render fidelity against full, per task", body)


if __name__ == "__main__":
    main()
