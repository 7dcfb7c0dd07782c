"""`pvfc bench` end to end with a reduced step count: bench.json carries every figure it promises.

Durations are recorded, never asserted; what is asserted are correctness properties the bench reports
(QP optimum = closed form inside the box, CasADi = C) and the presence and type of every key.
"""
from __future__ import annotations

import json
import math
import shutil
import statistics

import pytest

from pvfc.cli import main

CROSS_TOOLS = ("arm-none-eabi-gcc", "arm-linux-gnueabihf-gcc", "qemu-arm", "valgrind", "cc")


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    missing = [t for t in CROSS_TOOLS if shutil.which(t) is None]
    if missing:
        pytest.skip(f"{', '.join(missing)} not installed (.ci/run installs them)")
    out = tmp_path_factory.mktemp("bench")
    assert main(["bench", "--out", str(out), "--steps", "20000", "--duration", "1", "--samples", "300"]) == 0
    return json.loads((out / "bench.json").read_text())


def positive(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x) and x > 0


def test_bench_json_has_every_figure(bench):
    for key in ("c_step_ns", "casadi_python_step_ns", "qp_step_ns", "qp_quadprog_direct_ns",
                "callgrind_instructions_per_step"):
        assert positive(bench[key]), key
    assert bench["c_steps"] == 20000 and bench["samples"] == 1000
    assert set(bench["ratios"]) == {"qp_over_c", "qp_direct_over_c", "casadi_over_c"}
    assert all(positive(v) for v in bench["ratios"].values())
    for loop in ("master", "master_c", "own_loop"):
        assert positive(bench["real_time_factor"][loop]["real_time_factor"]), bench["real_time_factor"][loop]
    for prec in ("double", "float"):
        m4 = bench["cortex_m4"][prec]
        assert all(positive(m4[k]) for k in ("text", "data", "bss", "stack_step")), m4
    assert bench["armhf"]["armhf_double_vs_host_max_abs_T"] <= 1e-12
    assert bench["timing_cpu"] is None or bench["timing_cpu"] >= 0
    rounds = bench["timing_rounds"]
    assert rounds["rounds"] == 10 and bench["c_steps"] == 10 * 2000
    for key in ("c_step_ns", "qp_step_ns", "qp_quadprog_direct_ns", "qp_over_c", "qp_direct_over_c"):
        assert len(rounds[key]) == 10 and all(positive(v) for v in rounds[key]), key
    # each round's ratio is its own QP median over its own C median, the reported ratio their median
    for ratio, qp in (("qp_direct_over_c", "qp_quadprog_direct_ns"), ("qp_over_c", "qp_step_ns")):
        assert rounds[ratio] == pytest.approx([a / c for a, c in zip(rounds[qp], rounds["c_step_ns"])]), ratio
        assert bench["ratios"][ratio] == statistics.median(rounds[ratio]), ratio
    assert bench["c_step_ns"] == statistics.median(rounds["c_step_ns"])


def test_bench_targets_read_the_figures(bench):
    # the seed's goals, each against the figure bench.json holds elsewhere
    t = bench["targets"]
    assert set(t) == {"law_operations", "instructions_per_step", "instructions_clipped_line", "qp_direct_over_c",
                      "qp_over_c", "m4_float_instructions_per_step", "m4_float_text", "m4_float_stack",
                      "m4_double_text"}
    assert t["law_operations"]["value"] == bench["casadi_instructions"]["law"]
    assert t["instructions_per_step"]["value"] == bench["callgrind_instructions_per_step"]
    assert t["m4_float_text"]["value"] == bench["cortex_m4"]["float"]["text"]
    assert t["qp_direct_over_c"]["value"] == bench["ratios"]["qp_direct_over_c"]
    for name, entry in t.items():
        op, goal = entry["goal"].split()
        if entry["value"] is None:
            assert entry["met"] is None, name
        else:
            assert entry["met"] == (entry["value"] <= float(goal) if op == "<=" else entry["value"] >= float(goal))


def test_bench_solutions_agree(bench):
    # Inside the box the closed form is the minimum-norm solution of A T = tau_m, hence the QP optimum.
    assert bench["closed_form_inside_box"] > 0 and bench["qp_solved"] == bench["qp_samples"] == 300
    assert bench["qp_vs_closed_form_max_abs_T"] <= 1e-8
    assert bench["casadi_vs_c_max_abs_T"] <= 1e-12


def test_callgrind_counts_grow_with_steps(bench):
    runs = bench["callgrind"]["callgrind_runs"]
    assert runs["3000"] > runs["1000"] > 0


def test_the_breakdowns_account_for_the_totals(bench):
    """Per function, the instructions per step add up to the total (functions below 1 a step are left out),
    and the law kernel is the largest; on the Cortex-M4 image the largest symbol is a kernel (the law, or a rare
    one whose code is longer than the law's: the distribution over the null space)."""
    by_fn = bench["callgrind"]["callgrind_by_function"]
    total = bench["callgrind_instructions_per_step"]
    assert 0.97 * total <= sum(by_fn.values()) <= 1.001 * total, (sum(by_fn.values()), total)
    assert next(iter(by_fn)) == "seed_pvfc_law_raw" and by_fn["seed_pvfc_law_raw"] > total / 2
    for prec in ("double", "float"):
        m4 = bench["cortex_m4"][prec]
        sizes = m4["largest_symbols"]
        largest = next(iter(sizes))
        assert largest.startswith(("seed_pvfc_", "seed_casadi_")), largest
        assert sum(sizes.values()) <= m4["text"]


def test_the_longest_path_bounds_every_path_run(bench):
    """The per-call sum of the longest path has every part (each run called its kernels) and is at least what any
    run's samples cost on average: the rare paths' runs (a box 2 % and 30 % as wide, every sample refused) and the
    ordinary one; the runs took the paths they are for."""
    longest = bench["longest_path"]
    assert longest["missing"] == [], longest
    paths = bench["callgrind_paths"]
    for key, run in paths.items():
        assert longest["instructions"] >= run["callgrind_instructions_per_step"], (key, longest, run)
    assert longest["instructions"] >= bench["callgrind_instructions_per_step"]
    calls = {key: run["callgrind_calls"] for key, run in paths.items()}
    assert calls["clipped"].get("seed_pvfc_minimax_line_raw", 0) > 0 and calls["bad"].get("seed_pvfc_safe_raw", 0) > 0
    # the paper's line: the minimax gamma and no interval over the null space
    line = calls["clipped_line"]
    assert line.get("seed_pvfc_minimax_line_raw", 0) > 0 and line.get("seed_pvfc_interval_rows_raw", 0) == 0
    # the law once a sample: the rare path's second half is the finish kernel, its A from the structure kernel (the
    # seed's distribution goes by cables: its structure is A alone, and no matrix kernel is built)
    for run in calls.values():
        assert run.get("seed_pvfc_law_raw", 0) == run["seed_pvfc_step"], run
    assert 0 < line["seed_pvfc_finish_raw"] == line["seed_pvfc_structure_raw"] == line["seed_pvfc_minimax_end_raw"]
    assert line["seed_pvfc_minimax_line_raw"] == 6 * line["seed_pvfc_minimax_end_raw"]  # one line kernel per cable
    assert all("seed_pvfc_matrix_raw" not in run for run in calls.values())
    # the interval and the distribution run as loops: their rows kernel once per call
    assert calls["distributed"].get("seed_pvfc_distribute_rows_raw", 0) > 0
    # the structure is made once per sample that needs it: never more often than the interval, distribute, finish
    # (its A) and safe kernels run, and for every safe tension (the bad run's samples need nothing else)
    for run in calls.values():
        assert run.get("seed_pvfc_structure_raw", 0) <= (run.get("seed_pvfc_interval_rows_raw", 0)
                                                         + run.get("seed_pvfc_distribute_rows_raw", 0)
                                                         + run.get("seed_pvfc_finish_raw", 0)
                                                         + run.get("seed_pvfc_safe_raw", 0))
    assert calls["bad"]["seed_pvfc_structure_raw"] == calls["bad"]["seed_pvfc_safe_raw"]


def test_the_longest_path_reads_a_platforms_loops():
    """A platform's interval and distribution run as three kernels each (the support's once per support) inside the
    API's helpers: the longest path takes the helper's per-call cost (its loop included) where callgrind kept it,
    else the three kernels' calls per call of the rows kernel; a part no run called stays "missing"."""
    from pvfc.bench.bench import longest_path

    def run(per_call: dict, calls: dict) -> dict:
        return {"callgrind_per_call": per_call, "callgrind_calls": {"p_pvfc_step": 10, **calls},
                "callgrind_self": {"p_pvfc_step": 1000}}

    kernels = {f"p_pvfc_{k}_raw": 100.0 for k in ("law", "finish", "structure", "matrix", "minimax", "safe")}
    parts = {"p_pvfc_distribute_rows_raw": 50.0, "p_pvfc_distribute_support_raw": 10.0,
             "p_pvfc_distribute_end_raw": 200.0, "p_pvfc_interval_rows_raw": 40.0,
             "p_pvfc_interval_support_raw": 5.0, "p_pvfc_interval_end_raw": 3.0}
    counts = {"p_pvfc_distribute_rows_raw": 2, "p_pvfc_distribute_support_raw": 56, "p_pvfc_distribute_end_raw": 2,
              "p_pvfc_interval_rows_raw": 4, "p_pvfc_interval_support_raw": 80, "p_pvfc_interval_end_raw": 4}
    got = longest_path("p", {"a": run({**kernels, **parts}, counts)})
    assert got["parts_per_call"]["distribute"] == 50.0 + 28 * 10.0 + 200.0
    assert got["parts_per_call"]["interval"] == 40.0 + 20 * 5.0 + 3.0
    assert got["missing"] == []     # no repack function: gcc inlined the parameters' compare into the step
    helper = longest_path("p", {"a": run({**kernels, **parts, "p_distribute": 600.0}, counts)})
    assert helper["parts_per_call"]["distribute"] == 600.0
    # the step, the law and its finish kernel, then the structure, the interval and the distribution (longer than the
    # paper's line: the minimax gamma, the matrix and the structure kernel, the safe tension)
    assert helper["instructions"] == 100 + 100 + 100 + 100 + 143 + 600
    # GCC's clone of the helper (the step passes constant work pointers) is the helper
    clone = longest_path("p", {"a": run({**kernels, **parts, "p_distribute.constprop.0": 650.0,
                                         "p_minimax.isra.0": 120.0}, counts)})
    assert clone["parts_per_call"]["distribute"] == 650.0 and clone["parts_per_call"]["minimax"] == 120.0
    none = longest_path("p", {"a": run(kernels, {})})
    assert none["missing"] == ["interval", "distribute"]
    # without a matrix kernel (a structure of A alone) the paper's line takes the structure kernel once, for both
    arm = {k: v for k, v in kernels.items() if k != "p_pvfc_matrix_raw"}
    alone = longest_path("p", {"a": run({**arm, **parts, "p_distribute": 10.0}, counts)}, matrix=False)
    assert alone["missing"] == []
    assert alone["instructions"] == 100 + 100 + 100 + max(100 + 143 + max(200, 10), 200 + 100)
    with_matrix = longest_path("p", {"a": run({**kernels, **parts, "p_distribute": 10.0}, counts)})
    assert with_matrix["instructions"] == 100 + 100 + 100 + max(100 + 143 + max(200, 10), 200 + 100 + 100)
    # a platform's structure where the step calls the matrix kernel and the basis helper (its column loop inside)
    # itself: A, then the helper; without the helper's figure the structure is missing, not A alone
    platform = {k: v for k, v in kernels.items() if k != "p_pvfc_structure_raw"}
    folded = longest_path("p", {"a": run({**platform, **parts, "p_basis": 70.0, "p_distribute": 10.0}, counts)})
    assert folded["parts_per_call"]["structure"] == 100.0 + 70.0 and folded["missing"] == []
    unread = longest_path("p", {"a": run({**platform, **parts, "p_distribute": 10.0}, counts)})
    assert unread["missing"] == ["structure"]
    # the helper's second pass (the fixed pivots' basis not orthonormal), which the runs need not reach, is counted:
    # r more columns and pivots (r = 2 columns a call here) and the helper's own loop (40 / 4 a call) once more
    looped = run({**platform, **parts, "p_basis": 70.0, "p_distribute": 10.0, "p_pvfc_basis_column_raw": 20.0,
                  "p_pvfc_basis_pivot_raw": 10.0},
                 {**counts, "p_basis": 4, "p_pvfc_basis_column_raw": 8, "p_pvfc_basis_pivot_raw": 4})
    looped["callgrind_self"]["p_basis"] = 40
    worst = longest_path("p", {"a": looped})
    assert worst["parts_per_call"]["structure"] == 100.0 + 70.0 + 2 * (20.0 + 10.0) + 10.0


@pytest.mark.parametrize("options, message", [
    (["--samples", "0"], "--samples must be >= 1"),
    (["--samples", "-3"], "--samples must be >= 1"),
    (["--steps", "10"], "--steps must be at least 1000"),
    (["--duration", "0"], "--duration must be at least one control period"),
    (["--duration", "nan"], "--duration must be at least one control period"),
    (["--duration", "1e12"], "--duration 1e+12 s is 1e+15 periods"),
])
def test_bad_option_values_give_exit_status_2_before_any_work(tmp_path, capsys, options, message):
    out = tmp_path / "bench"
    assert main(["bench", "--out", str(out), "--no-cross", "--no-callgrind", "--no-master", *options]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_targets_judge_each_goal_and_only_a_shipped_robot():
    from pvfc.bench.bench import GOALS, targets

    figures = {"robot": "spatial8", "casadi_instructions": {"law": 3000}, "callgrind_instructions_per_step": 6000.5,
               "callgrind_instructions_per_step_clipped_line": None, "ratios": {"qp_direct_over_c": 10.0},
               "cortex_m4": {"float": {"text": 48 * 1024, "stack_step": 1025}, "double": {"error": "skipped"}},
               "qemu_mps2_an386_cortex_m4": {"error": "skipped"}}
    t = targets(figures, shipped=True)
    assert set(t) == {name for name, _, _ in GOALS["spatial8"]}
    assert t["law_operations"] == {"goal": "<= 3000", "value": 3000, "met": True}  # at the goal: met
    assert t["instructions_per_step"]["met"] is False
    assert t["qp_direct_over_c"]["met"] is True and t["m4_float_text"]["met"] is True
    assert t["m4_float_stack"]["met"] is False
    for absent in ("instructions_clipped_line", "m4_double_text", "m4_float_instructions_per_step"):
        assert t[absent] == {"goal": t[absent]["goal"], "value": None, "met": None}, absent
    assert targets(figures, shipped=False) == {}
    assert targets({**figures, "robot": "my_platform"}, shipped=True) == {}


def test_one_cpu_pins_the_timings_and_restores_the_mask():
    import os

    from pvfc.bench.bench import one_cpu

    if not hasattr(os, "sched_getaffinity"):
        pytest.skip("no CPU affinity on this platform")
    before = os.sched_getaffinity(0)
    with one_cpu() as cpu:
        assert os.sched_getaffinity(0) == {cpu} and cpu in before
    assert os.sched_getaffinity(0) == before


def test_one_cpu_times_as_it_is_where_affinity_is_refused(monkeypatch):
    import os

    from pvfc.bench.bench import one_cpu

    if not hasattr(os, "sched_getaffinity"):
        pytest.skip("no CPU affinity on this platform")
    before = os.sched_getaffinity(0)

    def refuse(pid, mask):
        raise PermissionError(1, "Operation not permitted")
    monkeypatch.setattr(os, "sched_setaffinity", refuse)
    with one_cpu() as cpu:
        assert cpu is None and os.sched_getaffinity(0) == before
