"""Monte-Carlo sweep around a base scenario: start points, gammas, wall stiffness and damping.

Runs go through any `concurrent.futures.Executor` (a ProcessPoolExecutor here; a Dask distributed
client's `get_executor()` runs the same tasks on a cluster). Every run has its own integer seed,
derived from the sweep seed and the run index, and draws its parameters from it alone, so a run
is reproducible by itself and the result does not depend on the executor or the order of completion.
"""
from __future__ import annotations

import math
from concurrent.futures import Executor
from dataclasses import dataclass, replace

import numpy as np

from pvfc.modeling.spec import RobotSpec, SpecError

from .run import Runner, RunOptions
from .scenario import Scenario, SweepSpec

# Worst case of each metric: the largest value ("max") or the smallest ("min").
WORST = {
    "tension_min": "min", "tension_max": "max", "tension_violations": "max", "tension_excess_max": "max",
    "energy_max": "max", "passivity_margin": "max", "energy_change": "max", "energy_wall_max": "max",
    "tracking_error_final": "max", "tracking_error_rms_last_revolution": "max",
    "alignment_mean_last_revolution": "min", "alignment_min_last_revolution": "min",
    "gamma_outside_box_samples": "max", "bad_samples": "max",
}


@dataclass(frozen=True)
class SweepTask:
    index: int
    seed: int
    scenario: Scenario
    spec: RobotSpec
    options: RunOptions


def run_seed(sweep_seed: int, index: int) -> int:
    return int(np.random.SeedSequence([sweep_seed, index]).generate_state(1, dtype=np.uint32)[0])


def _start_near(spec: RobotSpec, fns: dict, q0: np.ndarray, pos: tuple[float, float]) -> np.ndarray | None:
    """Joint angles with the end effector at `pos`, or None when `pos` is out of reach. Two links: the
    closed form on the spec's elbow branch; more: damped least squares from the base start q0 (keeps
    its branch of the redundant arm)."""
    from pvfc.modeling.checks import ik_track
    from pvfc.modeling.start import two_link_ik

    if spec.parallel:  # the base start moved in x, y: its height and orientation kept
        q = np.array(q0, dtype=float)
        q[:2] = pos[:2]
        return q
    if spec.nq == 2:
        try:
            return two_link_ik(spec.links[0].length, spec.links[1].length, pos[0], pos[1], spec.start.elbow)
        except ValueError:  # out of reach
            return None
    x0 = np.array(fns["fk"](q0)).ravel()
    targets = x0 + np.linspace(0.0, 1.0, 5)[1:, None] * (np.asarray(pos) - x0)
    q = ik_track(fns["fk"], fns["jacobian"], q0, targets)[-1]
    reached = np.linalg.norm(np.array(fns["fk"](q)).ravel() - np.asarray(pos))
    return q if reached < 1e-9 and np.all(np.isfinite(q)) else None


def draw_scenario(spec: RobotSpec, base: Scenario, sweep: SweepSpec, seed: int, field_energy=None) -> Scenario:
    """The base scenario with gamma, wall k, d and the start drawn from `seed`.

    Starts where V^T M V / 2 >= Ebar (no valid flywheel field) or out of reach are
    redrawn; `field_energy(q) -> float` does that check when given. SpecError when 100 draws find no
    admissible start."""
    from pvfc.modeling.robot import robot_model

    rng = np.random.default_rng(seed)
    q0, _ = base.initial_state(spec)
    fns = robot_model(spec).functions()
    x0 = np.array(fns["fk"](q0)).ravel()
    gamma = float(rng.uniform(*sweep.gamma))
    k = float(rng.uniform(*sweep.wall_k))
    d = float(rng.uniform(*sweep.wall_d))
    ebar = dict(base.parameters).get("Ebar", spec.controller.Ebar)
    for _ in range(100):
        r = sweep.start_jitter * math.sqrt(rng.uniform())
        phi = rng.uniform(0.0, 2.0 * math.pi)
        pos = (float(x0[0] + r * math.cos(phi)), float(x0[1] + r * math.sin(phi)), *(float(v) for v in x0[2:]))
        q = _start_near(spec, fns, q0, pos)
        if q is None:
            continue
        if field_energy is None or field_energy(q) < ebar:
            break
    else:
        raise SpecError(f"sweep around {base.name}, run seed {seed}: no admissible start (in reach, field energy "
                        f"below Ebar = {ebar:g} J) in 100 draws within {sweep.start_jitter:g} m of "
                        f"({x0[0]:.4g}, {x0[1]:.4g}) m; lower sweep.start_jitter")
    # two links: the start is the position (IK at run time, as in a scenario file); more: the joint angles
    # found here, with the drawn position kept for the record
    closed_form = spec.kind == "serial" and spec.nq == 2
    candidate = base.with_changes(start_position=pos, start_q=None if closed_form else tuple(float(v) for v in q))
    params = dict(base.parameters)
    params["gamma_nominal"] = gamma
    wall = replace(base.wall, k=k, d=d) if base.wall is not None else None
    return candidate.with_changes(name=f"{base.name}_sweep{seed}", parameters=tuple(params.items()), wall=wall)


def field_energy_check(spec: RobotSpec, base: Scenario):
    """q -> V^T M V / 2 with the base scenario's parameters (for draw_scenario's start check)."""
    from pvfc.modeling.controller import Controller

    p = base.parameter_vector(spec)
    field = Controller(spec).field_function
    return lambda q: float(field(q, p)[2])


def plan(spec: RobotSpec, base: Scenario, sweep: SweepSpec, runs: int, sweep_seed: int,
         options: RunOptions) -> list[SweepTask]:
    field_energy = field_energy_check(spec, base)
    tasks = []
    for i in range(runs):
        seed = run_seed(sweep_seed, i)
        tasks.append(SweepTask(i, seed, draw_scenario(spec, base, sweep, seed, field_energy), spec, options))
    return tasks


_RUNNERS: dict = {}  # per-process cache: building a Runner renders and hashes the C sources once


def run_task(task: SweepTask) -> dict:
    """One sweep run (top level, so process pools can pickle it). Returns its metrics and verdicts."""
    key = (task.spec, task.options)
    runner = _RUNNERS.get(key)
    if runner is None:
        runner = _RUNNERS[key] = Runner(task.spec, task.options)
    res = runner.run(task.scenario)
    s = task.scenario
    params = dict(s.parameters)
    m = {k: v for k, v in res.metrics.items() if k not in ("wall_time", "real_time_factor")}
    m["energy_change"] = m["energy_final"] - m["energy_initial"]
    # NaN/Inf -> None: results compare equal across executors and go to JSON as they are
    m = {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in m.items()}
    return {
        "index": task.index, "seed": task.seed, "passed": res.passed,
        "failed_verdicts": [v["verdict"] for v in res.verdicts if not v["ok"]],
        "gamma": params["gamma_nominal"], "wall_k": s.wall.k if s.wall else None,
        "wall_d": s.wall.d if s.wall else None, "start_position": list(s.start_position),
        "metrics": m,
    }


def execute(tasks: list[SweepTask], executor: Executor | None = None, progress=None) -> list[dict]:
    """Run the tasks serially (executor None) or on the executor; results in task order."""
    if executor is None:
        out = []
        for t in tasks:
            out.append(run_task(t))
            if progress:
                progress(1)
        return out
    futures = [executor.submit(run_task, t) for t in tasks]
    out = []
    for f in futures:
        out.append(f.result())
        if progress:
            progress(1)
    return out


def worst_cases(results: list[dict]) -> dict[str, dict]:
    """For every metric of WORST: the worst value over the runs and the seed of the run that gave it."""
    worst = {}
    for metric, sense in WORST.items():
        values = [(r["metrics"].get(metric), r["seed"]) for r in results]
        values = [(v, s) for v, s in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
        if not values:
            worst[metric] = {"value": None, "seed": None, "sense": sense}
            continue
        pick = max if sense == "max" else min
        v, s = pick(values, key=lambda vs: vs[0])
        worst[metric] = {"value": v, "seed": s, "sense": sense}
    return worst


def sweep_summary(base: Scenario, sweep: SweepSpec, sweep_seed: int, results: list[dict]) -> dict:
    return {
        "base": base.name, "seed": sweep_seed, "runs": len(results),
        "ranges": {"gamma": list(sweep.gamma), "wall_k": list(sweep.wall_k), "wall_d": list(sweep.wall_d),
                   "start_jitter": sweep.start_jitter},
        "failed": sum(not r["passed"] for r in results),
        "worst": worst_cases(results),
        "runs_detail": results,
    }
