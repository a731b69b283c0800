"""The thesis's comparison, every row rerun: the method beside PPO and a known-model controller.

    python tools/compare_baselines.py [--quick] [--json FILE] [--out DIR] [--maps H1 H2 H3]

Rows, on the thesis's start (-2, 0.5, pi/4) with each of H1, H2, H3:

- ``method``: `zccm launch deployments/thesis_hN.yaml`, exploration and control.
- ``ppo-matched``: PPO trained on the thesis's budget of 2926 observations, 5 seeds, each
  agent evaluated from the start (sim/steering_env.py, algorithms/ppo.py).
- ``ppo-converged``: the same with 1e5 observations; seed 0's policy also driven through the
  plan (`deployments/thesis_hN_ppo.yaml`: Zenoh, the clock, the latest-only sink).
- ``known-model``: the method's control law on the robot's true model and odometry
  (`deployments/thesis_h1_known.yaml`); the sensor map plays no part in it.
- ``seed003``: seed 003's Algorithm 1, a flat plan tracked by its model-free adaptive law,
  on the Pioneer simulated with its dynamics and driven by torques
  (`deployments/thesis_h1_seed003.yaml`); it reads the pose, no sensor map, so it is run
  once, under H1.

And on the camera plan's four starts (map ``camera``): the method (`thesis_camera.yaml`) and
``adaptive-camera``, seed 002's setting of a scale-free overhead camera applied to the PTZ
view (`thesis_camera_adaptive.yaml`); the same controller on a true overhead camera
(`thesis_overhead_adaptive.yaml`) is printed as map ``overhead``, and left out of --json,
whose maps are H1, H2, H3 and camera.

``--quick`` trains PPO on 1e4 observations instead of 1e5 and launches each plan once: a
smoke run of every row in minutes, not the comparison. The PPO rows need the baselines
extra; ``--controllers`` runs only the rows named (the others need none).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

from launching import ROOT, finish_table, launch

THESIS = {"method": (0.0114, 179), "ppo": (-0.0783, 2926)}  # H1: final distance, observations
SUCCESS = 0.05  # m
MAPS = ("H1", "H2", "H3")
CONTROLLERS = ("method", "ppo-matched", "ppo-converged", "known-model", "seed003",
               "adaptive-camera")
# what each row's controller is given, beyond the goal
KNOWS = {"method": "nothing: learns from the sensors",
         "ppo-matched": "the true pose, in its reward while training",
         "ppo-converged": "the true pose, in its reward while training",
         "known-model": "the robot's kinematics and drive; a start mark, then odometry",
         "seed003": "the robot's structure (constraint, which torques drive what); the pose",
         "adaptive-camera": "an overhead camera of unknown scale; its rotation"}


def row(controller: str, sensor_map: str, distances: list[float], observations: int,
        wall: float, control_s: float | None = None, **extra: object) -> dict:
    return {"controller": controller, "map": sensor_map, "observations": observations,
            "final_distance_mean": statistics.fmean(distances),
            "final_distance_std": statistics.pstdev(distances),
            "final_distance_worst": max(distances),
            "success_rate": sum(d < SUCCESS for d in distances) / len(distances),
            "runs": len(distances), "wall_s": wall, "distances": distances,
            "control_sim_s": control_s, "knows": KNOWS[controller], **extra}


def launched(plan: str, overrides: list[str], out: Path, runs: int,
             port: int) -> tuple[list[float], int, float, float]:
    """(final distances, observations of the first launch, wall s in all, mean sim s of a
    control run) of ``runs`` launches."""
    distances, observations, wall, times = [], 0, 0.0, []
    for k in range(runs):
        report, seconds = launch(ROOT / "deployments" / plan, overrides, out / f"run{k}", port)
        distances += [r["final_distance"] for r in report["runs"]]
        times += [r["sim_time_s"] for r in report["runs"]]
        observations = observations or report["observations"]["total"]
        wall += seconds
    return distances, observations, wall, statistics.fmean(times)


def ppo_rows(budget_name: str, label: str, sensor_map: str, seeds: int, out: Path,
             port: int) -> dict:
    from zccm.algorithms import ppo
    from zccm.sim.steering_env import SteeringTask

    task = SteeringTask(sensor_map=sensor_map)
    budget = ppo.BUDGETS[budget_name]
    distances, observations, wall, policy = [], 0, 0.0, None
    for seed in range(seeds):
        trained = ppo.train(task, budget, seed)
        distances.append(ppo.evaluate(trained.model, task)[0])
        observations, wall = trained.observations, wall + trained.wall_s
        path = ppo.save(trained, out / "policies" / f"{label}-{sensor_map}-seed{seed}")
        policy = policy or path
    extra: dict[str, object] = {}
    if label == "ppo-converged" and policy is not None:
        plan = f"thesis_h{sensor_map[1]}_ppo.yaml"
        through, _, seconds, _ = launched(plan, [f"controller.policy={policy}"],
                                          out / f"plan-{sensor_map}", 1, port)
        extra = {"plan_final_distance": through[0], "plan_wall_s": seconds}
    return row(label, sensor_map, distances, observations, wall, **extra)


def table(rows: list[dict]) -> list[str]:
    lines = ["| controller | map | observations | final distance mean (m) | std | worst |"
             " success (< 0.05 m) | runs | control (sim s) | wall (s) | through the plan (m) |"
             " knows |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        plan, control = r.get("plan_final_distance"), r.get("control_sim_s")
        lines.append(f"| {r['controller']} | {r['map']} | {r['observations']} |"
                     f" {r['final_distance_mean']:.4f} | {r['final_distance_std']:.4f} |"
                     f" {r['final_distance_worst']:.4f} | {r['success_rate']:.0%} |"
                     f" {r['runs']} | {'-' if control is None else f'{control:.1f}'} |"
                     f" {r['wall_s']:.1f} |"
                     f" {'-' if plan is None else f'{plan:.4f}'} | {r['knows']} |")
    return lines


def figure(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    markers = {"H1": "o", "H2": "s", "H3": "^"}
    for index, name in enumerate(dict.fromkeys(r["controller"] for r in rows)):
        for r in (r for r in rows if r["controller"] == name):
            ax.scatter([max(r["observations"], 1)] * len(r["distances"]), r["distances"],
                       marker=markers.get(r["map"], "o"), color=f"C{index}",
                       label=f"{name} {r['map']}", alpha=0.7)
    ax.scatter([THESIS["method"][1]], [THESIS["method"][0]], marker="*", s=150, color="k",
               label="thesis: method, H1")
    ax.scatter([THESIS["ppo"][1]], [abs(THESIS["ppo"][0])], marker="x", s=100, color="k",
               label="thesis: PPO, H1 (|mean|)")
    ax.axhline(SUCCESS, color="grey", lw=0.8, ls="--")
    ax.set(xscale="log", yscale="log", xlabel="observations used to learn",
           ylabel="final distance to the origin (m)")
    ax.legend(fontsize=6, ncol=3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="a smaller budget: not the comparison")
    parser.add_argument("--json", type=Path, help="write every row here")
    parser.add_argument("--markdown", type=Path, help="also write the table here")
    parser.add_argument("--figure", type=Path, default=ROOT / "docs" / "baselines.png")
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "baselines")
    parser.add_argument("--maps", nargs="+", choices=MAPS, default=list(MAPS))
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--controllers", nargs="+", choices=CONTROLLERS,
                        default=list(CONTROLLERS))
    args = parser.parse_args()
    chosen = set(args.controllers)
    if chosen & {"ppo-matched", "ppo-converged"}:
        try:
            from zccm.algorithms import ppo  # noqa: F401
        except ImportError as exc:  # a SetupError (an ImportError's wording) names the extra
            sys.exit(str(exc))
        except Exception as exc:
            sys.exit(str(exc))
    launches = 1 if args.quick else 3
    converged = "quick" if args.quick else "converged"
    started = time.perf_counter()
    rows: list[dict] = []

    def add(new: dict) -> None:
        rows.append(new)
        print(table(rows)[-1], flush=True)

    for index, name in enumerate(args.maps):
        out = args.out / name
        port = 18400 + 10 * index
        if "method" in chosen:
            distances, observations, wall, control = launched(
                f"thesis_h{name[1]}.yaml", [], out / "method", launches, port)
            add(row("method", name, distances, observations, wall, control))
        if "ppo-matched" in chosen:
            add(ppo_rows("matched", "ppo-matched", name, args.seeds, out, port + 1))
        if "ppo-converged" in chosen:
            add(ppo_rows(converged, "ppo-converged", name, args.seeds, out, port + 2))
        if "known-model" in chosen:
            distances, _, wall, control = launched(
                "thesis_h1_known.yaml", [f"sensor.map={name}"], out / "known", launches,
                port + 3)
            add(row("known-model", name, distances, 0, wall, control))
        if "seed003" in chosen and name == "H1":
            distances, _, wall, control = launched("thesis_h1_seed003.yaml", [],
                                                   out / "seed003", launches, port + 4)
            add(row("seed003", name, distances, 0, wall, control))
    out, port = args.out / "camera", 18490
    for label, plan, launches_here in (("method", "thesis_camera.yaml", 1),
                                       ("adaptive-camera", "thesis_camera_adaptive.yaml",
                                        launches),
                                       ("adaptive-camera", "thesis_overhead_adaptive.yaml",
                                        launches)):
        if label not in chosen:
            continue
        distances, observations, wall, control = launched(
            plan, [], out / plan.split(".")[0], launches_here, port)
        where = "overhead" if "overhead" in plan else "camera"
        add(row(label, where, distances, observations, wall, control))
    lines = table(rows)
    lines.append("")
    quick = ("QUICK RUN (1e4 PPO observations, one launch per plan): not the full comparison. "
             if args.quick else "")
    lines.append(f"{quick}Every row in {time.perf_counter() - started:.0f} s.")
    finish_table(lines, args.markdown)
    figure(rows, args.figure)
    if args.json:
        args.json.write_text(json.dumps([r for r in rows if r["map"] != "overhead"], indent=1))


if __name__ == "__main__":
    main()
