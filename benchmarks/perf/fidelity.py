"""Image fidelity of ``render_quality="fast"`` against ``"full"``: PSNR and SSIM on all 40 tasks.

``python -m benchmarks.perf.fidelity [--suite eval] [--size 128]`` steps a full-quality and a
fast-quality scene of each task with the same seeded random actions (physics is identical,
only the meshes drawn differ) and compares their agentview frames at the start (after settling),
after 40 and after 80 steps. Prints one row per task and the distribution.
"""

from __future__ import annotations

import argparse
import time
import xml.etree.ElementTree as ET
from pathlib import Path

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


TIMED_FRAMES = 30
"""Frames timed per renderer and task, after one untimed frame each."""


def frame_times(scene, size: int = 128) -> dict[str, float]:
    """Median ms per agentview frame of ``scene``'s state: ``full``, ``fast``, and ``fast`` with every mesh decimated.

    The three renderers draw in turn, frame by frame, so that a change of load on the machine hits all three.
    """
    import statistics

    from mugil_envs.sim.fast_render import FastRenderModel
    from mugil_envs.sim.render import SceneRenderer

    xml, model, data = scene.base.model.get_xml(), scene.model, scene.data
    twins = {"fast": FastRenderModel(xml, model), "fast, every mesh decimated": FastRenderModel(xml, model, whole=())}
    targets = {"full": (model, data), **{name: (t.model, t.sync(model, data)) for name, t in twins.items()}}
    renderers = {name: SceneRenderer(m, size, ("agentview",)) for name, (m, _) in targets.items()}
    try:
        times: dict[str, list[float]] = {name: [] for name in targets}
        for frame in range(TIMED_FRAMES + 1):
            for name, renderer in renderers.items():
                start = time.perf_counter()
                renderer.render(targets[name][1])
                if frame:  # the first frame of each is not timed
                    times[name].append(time.perf_counter() - start)
        return {name: 1e3 * statistics.median(t) for name, t in times.items()}
    finally:
        for renderer in renderers.values():
            renderer.close()


def compare_task(task, size: int = 128, seed: int = 0) -> tuple[list[tuple[float, float]], dict[str, float]]:
    """(PSNR, SSIM) of fast against full at each of :data:`CHECKPOINTS` for one task, and :func:`frame_times`."""
    from mugil_envs.sim.scene import LiberoScene

    scenes = [LiberoScene(task, render_quality=q) for q in ("full", "fast")]
    try:
        for scene in scenes:
            scene.reset(init_state=0, placement_seed=seed)
            for _ in range(10):
                scene.step(np.array([0, 0, 0, 0, 0, 0, -1.0]))
        times = frame_times(scenes[0], size)
        actions = np.random.default_rng(seed).uniform(-1, 1, (CHECKPOINTS[-1], 7))
        scores, done = [], 0
        for checkpoint in CHECKPOINTS:
            for action in actions[done:checkpoint]:
                for scene in scenes:
                    scene.step(action)
            done = checkpoint
            full, fast = (scene.render(("agentview",), size)["agentview"] for scene in scenes)
            scores.append((psnr(full, fast), ssim(full, fast)))
        return scores, times
    finally:
        for scene in scenes:
            scene.close()


def _settled_scene(task, seed: int = 0):
    from mugil_envs.sim.scene import LiberoScene

    scene = LiberoScene(task, render_quality="full")
    scene.reset(init_state=0, placement_seed=seed)
    for _ in range(10):
        scene.step(np.array([0, 0, 0, 0, 0, 0, -1.0]))
    return scene


def fast_psnr(scene, full: np.ndarray, whole: set[str], size: int = 128) -> float:
    """PSNR against ``full`` of ``scene``'s agentview drawn ``fast`` with the meshes ``whole`` (digests) drawn whole."""
    from mugil_envs.sim.fast_render import FastRenderModel
    from mugil_envs.sim.render import SceneRenderer

    twin = FastRenderModel(scene.base.model.get_xml(), scene.model, whole=whole)
    renderer = SceneRenderer(twin.model, size, ("agentview",))
    try:
        return psnr(full, renderer.render(twin.sync(scene.model, scene.data))["agentview"])
    finally:
        renderer.close()


def choose_whole(tasks, size: int = 128, target: float = 31.0, chosen: dict | None = None) -> dict[str, dict]:
    """The meshes ``fast`` should draw whole so that each task's first frame reaches ``target`` dB (greedy).

    Per task below ``target`` with the meshes chosen so far: one sweep measures, for every other
    decimated visual mesh of over ``DEFAULT_MAX_FACES`` faces, the PSNR gained by drawing it whole;
    the meshes are then added in order of that gain until the frame reaches ``target``. Returns
    digest -> ``{"file", "faces", "chosen_on", "gain_db"}`` (the task and gain where it was chosen).
    """
    import mujoco

    from mugil_envs.sim.fast_render import DEFAULT_MAX_FACES, visual_only_meshes
    from mugil_envs.sim.meshes import file_digest
    from mugil_envs.sim.render import SceneRenderer

    chosen = dict(chosen or {})
    for task in tasks:
        scene = _settled_scene(task)
        try:
            renderer = SceneRenderer(scene.model, size, ("agentview",))
            full = renderer.render(scene.data)["agentview"]
            renderer.close()
            current = fast_psnr(scene, full, set(chosen), size)
            if current >= target:
                continue
            model = scene.model
            files = {m.get("name"): m.get("file") for m in ET.fromstring(scene.base.model.get_xml()).iter("mesh")}
            faces = {
                mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_MESH, i): int(model.mesh_facenum[i])
                for i in range(model.nmesh)
            }
            candidates = {
                file_digest(files[m]): m
                for m in visual_only_meshes(model)
                if files.get(m) and faces[m] > DEFAULT_MAX_FACES
            }
            gains = sorted(
                ((fast_psnr(scene, full, {*chosen, d}, size) - current, d) for d in candidates if d not in chosen),
                reverse=True,
            )
            for gain, digest in gains:
                if current >= target or gain <= 0:
                    break
                name = candidates[digest]
                chosen[digest] = {
                    "file": "/".join(Path(files[name]).parts[-3:]),
                    "faces": faces[name],
                    "chosen_on": f"{task.suite} {task.index}",
                    "gain_db": round(gain, 2),
                }
                current = fast_psnr(scene, full, set(chosen), size)
        finally:
            scene.close()
    return chosen


def main(argv: list[str] | None = None) -> None:
    """Compare every task of ``--suite`` and print the per-task and distribution tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="eval", help="a suite name, or 'eval' for the four evaluation suites")
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--write", action="store_true", help="also write benchmarks/perf/results/fidelity.md")
    parser.add_argument(
        "--choose",
        action="store_true",
        help="choose the meshes fast draws whole (mugil_envs/sim/data/whole_meshes.json), then compare",
    )
    parser.add_argument("--target", type=float, default=31.0, help="--choose: first-frame PSNR each task must reach")
    parser.add_argument("--note", default="", help="a sentence for the report's header (e.g. what else ran)")
    args = parser.parse_args(argv)
    suites = EVAL_SUITES if args.suite == "eval" else (args.suite,)
    from mugil_envs.progress import progress_bar

    tasks = [t for s in suites for t in suite_tasks(check_suite(s))]
    if args.choose:
        from mugil_envs.files import write_json_atomic
        from mugil_envs.sim import fast_render

        chosen = choose_whole(progress_bar(tasks, desc="choose", leave=False), args.size, args.target)
        write_json_atomic(
            fast_render.WHOLE_MESHES,
            {
                "chosen_by": "python -m benchmarks.perf.fidelity --choose"
                + (f" --suite {args.suite}" if args.suite != "eval" else ""),
                "date": time.strftime("%Y-%m-%d"),
                "target_db": args.target,
                "size": args.size,
                "meshes": dict(sorted(chosen.items(), key=lambda kv: kv[1]["file"])),
            },
        )
        fast_render.whole_meshes.cache_clear()
        print(f"{len(chosen)} meshes drawn whole: {fast_render.WHOLE_MESHES}")
    rows = [
        "| suite | task | PSNR dB start / 40 / 80 | SSIM start / 40 / 80 | ms / frame: full, fast, fast with "
        "every mesh decimated | fast / every mesh decimated |",
        "|---|---|---|---|---|---|",
    ]
    print("\n".join(rows))
    psnrs, ssims, slower = [], [], []
    for task in progress_bar(tasks, desc="tasks", leave=False):
        scores, times = compare_task(task, args.size)
        psnrs += [p for p, _ in scores]
        ssims += [s for _, s in scores]
        p = " / ".join(f"{p:.1f}" for p, _ in scores)
        s = " / ".join(f"{s:.3f}" for _, s in scores)
        ratio = times["fast"] / times["fast, every mesh decimated"]
        if min(x for x, _ in scores) >= 30 and ratio > 2:
            slower.append(f"{task.suite} {task.index} ({ratio:.2f}x)")
        ms = ", ".join(f"{t:.1f}" for t in times.values())
        rows.append(f"| {task.suite} | {task.index} | {p} | {s} | {ms} | {ratio:.2f} |")
        print(rows[-1], flush=True)
    below = sum(1 for t in range(len(tasks)) if min(psnrs[3 * t : 3 * t + 3]) < 30)
    q = np.percentile(psnrs, [0, 10, 50, 90, 100])
    summary = (
        f"PSNR over {len(psnrs)} frames: min {q[0]:.1f}, p10 {q[1]:.1f}, median {q[2]:.1f}, "
        f"p90 {q[3]:.1f}, max {q[4]:.1f} dB; SSIM min {min(ssims):.3f}, median {np.median(ssims):.3f}; "
        f"tasks with a frame under 30 dB: {below}/{len(tasks)}; tasks that reach 30 dB only above twice the frame "
        f"time of every mesh decimated: {', '.join(slower) or 'none'}"
    )
    print("\n" + summary)
    if args.write:
        from benchmarks.perf.report import write_report

        body = (
            "Full and fast scenes stepped with the same seeded random actions, agentview "
            f"{args.size}², compared after settling and after 40 and 80 steps.\n\n{summary}\n\n" + "\n".join(rows)
        )
        write_report("fidelity", "Fast-render fidelity against full, per task", body, note=args.note)


if __name__ == "__main__":
    main()
