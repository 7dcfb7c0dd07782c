"""Generated C against the CasADi Functions it was generated from."""
from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest
from conftest import BUILDS, REPO, ROBOTS, random_states

from pvfc.buildcache import cached_directory
from pvfc.codegen.cbuild import BuildOptions, CController, build_shared
from pvfc.codegen.generate import render_controller, write_files
from pvfc.modeling import interface as itf
from pvfc.modeling.start import start_configuration
from pvfc.modeling.variables import parameter_slices, parameter_vector_default
from pvfc.runtime.build import build_key


def _reference(controller, **inputs):
    out = controller.step(**inputs)
    return {name: np.array(v).ravel() for name, v in out.items()}


def _c_outputs(c: CController) -> dict[str, np.ndarray]:
    """Every member of the C output struct and state, by its interface name (state under its next-port name)."""
    got = {p.name: np.array(getattr(c.output, p.name), dtype=float).ravel() for p in itf.output_ports()}
    for p in itf.STEP_OUTPUTS:
        if p.state:
            got[p.name] = np.array(getattr(c.state, p.state), dtype=float).ravel()
    return got


@pytest.mark.parametrize("robot", BUILDS)
def test_c_step_equals_casadi_on_random_states(robot, specs, controllers, c_libraries):
    _step_equals_casadi_on_random_states(specs[robot], controllers[robot], c_libraries[(robot, "double")])


@pytest.mark.skipif(shutil.which("nm") is None, reason="binutils nm not installed")
@pytest.mark.parametrize("robot", ["seed", "spatial8"])
def test_a_build_for_size_keeps_minmax_out_of_line_and_equals_casadi(robot, specs, controllers, build_cache,
                                                                     c_libraries):
    """-Os (__OPTIMIZE_SIZE__): the kernels call fmin and fmax out of line and, but the law, their comparisons and
    logical and/or too (the flash a Cortex-M image saves), and the step is CasADi's on the random states as at -O2;
    at -O2 the wrappers are inlined away."""
    spec, ctl = specs[robot], controllers[robot]
    files = render_controller(spec, ctl)
    source = files[f"{robot}_casadi.c"]
    # the law's body: CasADi's static function behind the law's entry point
    entry = re.search(rf"int {robot}_pvfc_law_raw\(const casadi_real\*\* arg.*\n  return (casadi_f\d+)\(", source)
    start = source.index(f"static int {entry.group(1)}(")
    law = source[start:source.index("\n}\n", start)]
    assert "casadi_fmin_call(" in law and "casadi_fmin(" not in law
    assert re.search(r"=\(a\d+<=?a\d+\);", law) and not re.search(r"casadi_(lt|le|and|or)_call\(", law)
    helpers = {"fmin", "fmax", "lt", "le", "and", "or"}
    assert all(source.count(f"casadi_{fn}_call(") > 10 for fn in helpers)
    libs = {"-Os": _library(build_cache, spec, files, BuildOptions(opt="-Os"), "Os"),
            "-O2": c_libraries[(robot, "double")]}

    def wrappers(lib) -> set[str]:
        out = subprocess.run(["nm", str(lib)], check=True, capture_output=True, text=True).stdout
        return {fn for fn in helpers for line in out.splitlines() if line.split()[-1].startswith(f"casadi_{fn}_call")}
    assert wrappers(libs["-Os"]) == helpers
    assert wrappers(libs["-O2"]) == set()
    _step_equals_casadi_on_random_states(spec, ctl, libs["-Os"])


@pytest.mark.parametrize("robot", ["seed", "arm3c8", "spatial8"])
def test_the_own_math_double_build_follows_casadi(robot, specs, controllers, build_cache):
    """<ROBOT>_OWN_MATH: the controller's own sin, cos and exp in double, within 1 ulp of libm's (the C library's,
    which CasADi evaluates with) but not always its bits. On the random states most steps are still within 1e-12
    of CasADi; where a last bit moves a decision (a rank or guard threshold met almost exactly) the step takes
    the other branch. Measured: seed 100 % within 1e-12; arm3c8 99.33 %, 3 of 1,200 statuses other; spatial8
    99.75 % (the gamma interval's ends, 6e-12), statuses equal."""
    spec, ctl = specs[robot], controllers[robot]
    files = render_controller(spec, ctl)
    lib = _library(build_cache, spec, files, BuildOptions(extra=(f"-D{robot.upper()}_OWN_MATH",)), "own_math")
    if shutil.which("nm"):   # the macro took effect: libm's sin, cos and exp are not called
        undefined = subprocess.run(["nm", "-u", str(lib)], check=True, capture_output=True, text=True).stdout.split()
        assert not {"sin", "cos", "sincos", "exp"} & set(undefined), undefined
    errors: list[tuple[float, bool]] = []
    _step_equals_casadi_on_random_states(spec, ctl, lib, errors)
    err = np.array([e for e, _ in errors])
    same_status = np.mean([s for _, s in errors])
    summary = (f"{robot}: {np.mean(err <= 1e-12):.2%} of {err.size} states within 1e-12, median {np.median(err):.2g}, "
               f"statuses equal {same_status:.2%}")
    print(summary)
    assert np.mean(err <= 1e-12) >= 0.98 and np.median(err) <= 1e-14 and same_status >= 0.99, summary


def _library(build_cache, spec, files: dict[str, str], options: BuildOptions, tag: str):
    """The controller's shared library built from `files` with `options`, in the run's build cache."""
    def make(work):
        write_files(files, work)
        build_shared(spec, work, work / "libctl.so", options)
    return cached_directory(build_cache, f"test_c_{spec.name}_{tag}_{build_key(files, options, 'test c')}",
                            make) / "libctl.so"


def _step_equals_casadi_on_random_states(spec, ctl, lib, errors: list[tuple[float, bool]] | None = None) -> None:
    """errors: given, each state's largest relative error and whether its status equals the reference's are
    appended to it instead of the 1e-12 bound being asserted."""
    c = CController(spec, lib)
    lengths, potential = ctl.model.functions()["lengths"], ctl.model.functions()["potential"]
    slices = parameter_slices(spec)
    rng = np.random.default_rng(20261213)
    worst, statuses, modes, distributed, moved = 0.0, set(), set(), 0, 0
    states = random_states(spec, rng, 1200)
    for q, dq, qf, p in states:
        if rng.uniform() < 0.2:  # a narrow box: adaptive mode often finds its interval empty (the minimax path)
            p = p.copy()
            p[slices["T_max"]] = p[slices["T_min"]] + rng.uniform(0.01, 0.5) * (p[slices["T_max"]] - p[slices["T_min"]])
        T_hold = rng.uniform(0.0, 5.0, spec.nt)
        # books: the previous sample a little way back along dq, or none (Ef < 0)
        l_prev = np.array(lengths(q - 1e-3 * dq)).ravel()
        U_prev = float(potential(q - 1e-3 * dq))  # gravity's books (0 without gravity)
        Ef = float(rng.choice([-1.0, rng.uniform(0.0, 2.0)]))
        h = 1e-3 if rng.uniform() > 0.03 else -1.0  # a few invalid steps: the safe kernel's path
        c.set_parameter_vector(p)
        c.state.qf[:] = list(qf)
        c.state.Ef = Ef
        c.state.l_prev[:] = list(l_prev)
        c.state.U_prev = U_prev
        c.state.T_hold[:] = list(T_hold)
        c.state.ready = 1.0  # set by hand, not by init: mark it initialised (the reference's default)
        c.step(q, dq, h)
        ref = _reference(ctl, q=q, dq=dq, qf=qf, Ef=Ef, l_prev=l_prev, U_prev=U_prev, T_hold=T_hold, h=h, p=p)
        got = _c_outputs(c)
        assert set(got) == set(ref)
        state_worst = max(float(np.max(np.abs(value - ref[key]) / np.maximum(1.0, np.abs(ref[key]))))
                          for key, value in got.items())
        if errors is not None:
            errors.append((state_worst, bool(got["status"][0] == ref["status"][0])))
        else:
            worst = max(worst, state_worst)
        statuses.add(int(got["status"][0]))
        line = got["T_a"] + got["gamma"][0] * got["T_b"]
        lo, hi = p[slices["T_min"]], p[slices["T_max"]]
        if not int(got["status"][0]) & 28 and np.any((line < lo) | (line > hi)) and np.all(
                (got["T"] >= lo) & (got["T"] <= hi)) and not int(got["status"][0]) & 2:
            distributed += 1  # the line's tension left the box, the delivered one is inside: the distribute kernel
        if not int(got["status"][0]) & 28 and min(np.max(np.abs(got["T"] - line)),
                                                  np.max(np.abs(got["T"] - np.clip(line, lo, hi)))) > 1e-9:
            moved += 1  # a good sample's tension is neither the line's nor the line's clipped into the box
        modes.add((int(p[slices["energy_guard"]][0]), int(p[slices["flywheel_update"]][0])))
    assert worst <= 1e-12, f"max relative C-vs-CasADi error {worst:.3g}"
    # the random set must exercise the ordinary path, flagged paths (64: the guard emptied the flywheel)
    # and every combination of the guard and the flywheel update
    assert 0 in statuses and len(statuses) > 1 and any(s & 64 for s in statuses), statuses
    # the kernels' every path: a clipped sample (minimax), bad samples (the safe tension), the guard's bit
    assert any(s & 2 for s in statuses) and any(s & 28 for s in statuses), statuses
    assert modes == {(0, 0), (0, 1), (1, 0), (1, 1)}, modes
    # the null-space search moves a line tension that leaves the box into it; a build without it never moves one
    # off the line (it delivers the line's tension, clipped in adaptive mode or within round-off of the box)
    if spec.controller.null_space_search:
        assert distributed >= 10 and moved >= 10, (distributed, moved)
    else:
        assert moved == 0, moved


@pytest.mark.parametrize("robot", BUILDS)
def test_c_step_with_invalid_tension_limits_equals_casadi(robot, specs, controllers, c_libraries):
    """Tension limits made invalid (T_min > T_max, NaN, +-1e9, negative) on one cable, then valid again, in one C
    controller whose parameters change from step to step: the safe tension stays in the box the params kernel
    cached for the current limits (p_box), as CasADi's one-piece step computes it, to 1e-12."""
    spec, ctl = specs[robot], controllers[robot]
    c = CController(spec, c_libraries[(robot, "double")])
    lengths = ctl.model.functions()["lengths"]
    sl = parameter_slices(spec)
    rng = np.random.default_rng(20261221)
    worst, refused, kept = 0.0, 0, 0
    for k, (q, dq, qf, p) in enumerate(random_states(spec, rng, 240)):
        p = p.copy()
        broken = k % 3 != 2  # every third sample valid again: the cached box must follow
        if broken:
            i = int(rng.integers(spec.nt))
            if rng.uniform() < 0.4:
                p[sl["T_min"].start + i] = p[sl["T_max"].start + i] + rng.uniform(0.1, 2.0)
            else:
                key = "T_min" if rng.uniform() < 0.5 else "T_max"
                p[sl[key].start + i] = rng.choice([np.nan, 1e9, -1e9, -1.0])
        T_hold = rng.uniform(0.0, 5.0, spec.nt)
        l_prev = np.array(lengths(q - 1e-3 * dq)).ravel()
        c.set_parameter_vector(p)
        c.state.qf[:] = list(qf)
        c.state.Ef = -1.0
        c.state.l_prev[:] = list(l_prev)
        c.state.U_prev = 0.0
        c.state.T_hold[:] = list(T_hold)
        c.state.ready = 1.0
        c.step(q, dq, 1e-3)
        ref = _reference(ctl, q=q, dq=dq, qf=qf, Ef=-1.0, l_prev=l_prev, U_prev=0.0, T_hold=T_hold, h=1e-3, p=p)
        got = _c_outputs(c)
        for key, value in got.items():
            both_nan = np.isnan(value) & np.isnan(ref[key])
            err = np.where(both_nan, 0.0, np.abs(value - ref[key]) / np.maximum(1.0, np.abs(ref[key])))
            worst = max(worst, float(np.max(err)))
        if broken and int(got["status"][0]) & 4:
            refused += 1
            assert np.all(np.isfinite(got["T"])) and np.all(got["T"] >= 0.0), got["T"]
        kept += not broken and not int(got["status"][0]) & 4
    assert worst <= 1e-12, f"max relative C-vs-CasADi error {worst:.3g}"
    assert refused >= 100 and kept >= 40, (refused, kept)


@pytest.mark.parametrize("robot", BUILDS)
def test_c_init_equals_casadi(robot, specs, controllers, c_libraries):
    spec, ctl = specs[robot], controllers[robot]
    c = CController(spec, c_libraries[(robot, "double")])
    rng = np.random.default_rng(7)
    for q, dq, _, p in random_states(spec, rng, 200, speed=0.3):
        c.set_parameter_vector(p)
        status = c.init(q, dq)
        ref = {k: np.array(v).ravel() for k, v in ctl.init(q=q, dq=dq, p=p).items()}
        assert status == int(ref["status"][0])
        np.testing.assert_allclose(c.qf, ref["qf"], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose([c.state.Ef], ref["Ef"], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(c.state.l_prev[:], ref["l_prev"], rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("robot", ROBOTS)
def test_committed_generated_sources_are_what_generate_writes_today(robot, specs, controllers):
    files = render_controller(specs[robot], controllers[robot])
    committed = REPO / "generated" / robot
    assert sorted(p.name for p in committed.iterdir()) == sorted(files)
    for name, text in files.items():
        assert (committed / name).read_bytes() == text.encode("utf-8"), f"generated/{robot}/{name} is stale"
    # and rendering is deterministic within one process
    assert render_controller(specs[robot], controllers[robot]) == files


def test_every_generated_file_has_the_provenance_header(specs, controllers):
    for robot in ROBOTS:
        for name, text in render_controller(specs[robot], controllers[robot]).items():
            first = text.splitlines()[0]
            assert "generated by pvfc" in first and "do not edit" in first, (robot, name, first)


@pytest.mark.skipif(shutil.which("nm") is None, reason="binutils nm not installed")
@pytest.mark.parametrize("robot", BUILDS)
def test_no_heap_no_stdio_in_the_library(robot, c_libraries):
    undefined = subprocess.run(["nm", "-D", "--undefined-only", str(c_libraries[(robot, "double")])],
                               capture_output=True, text=True, check=True).stdout
    symbols = {line.split()[-1].split("@")[0] for line in undefined.splitlines() if line.strip()}
    forbidden = {"malloc", "calloc", "realloc", "free", "printf", "fprintf", "puts", "fopen", "sprintf",
                 "snprintf", "fwrite", "putchar"}
    assert not symbols & forbidden, symbols & forbidden


def test_two_controllers_side_by_side_do_not_interfere(seed_spec, c_libraries):
    lib = c_libraries[("seed", "double")]
    a, b, solo = (CController(seed_spec, lib) for _ in range(3))
    q = start_configuration(seed_spec)
    dq = np.array([0.1, -0.2])
    b.params.gamma_nominal = 3.0
    b.params.Ebar = 1.7
    for c in (a, b, solo):
        c.init(q, dq)
    for _ in range(50):
        a.step(q, dq, 1e-3)
        b.step(q, dq, 1e-3)
        solo.step(q, dq, 1e-3)
    np.testing.assert_array_equal(a.T, solo.T)
    np.testing.assert_array_equal(a.qf, solo.qf)
    assert not np.allclose(a.T, b.T)


@pytest.mark.parametrize("robot", BUILDS)
def test_float_build_tracks_double(robot, specs, c_libraries):
    """Single precision on states the controller meets in normal operation (near the start, valid)."""
    spec = specs[robot]
    cd = CController(spec, c_libraries[(robot, "double")])
    cf = CController(spec, c_libraries[(robot, "float")], use_float=True)
    rng = np.random.default_rng(3)
    q0 = start_configuration(spec)
    worst, compared = 0.0, 0
    for _ in range(300):
        q = q0 + rng.normal(0, 0.01, spec.nq)
        dq = rng.normal(0, 0.2, spec.nq)
        for c in (cd, cf):
            c.init(q, dq)
        sd, sf = cd.step(q, dq, 1e-3), cf.step(q, dq, 1e-3)
        if sd == 0 and sf == 0:
            worst = max(worst, float(np.max(np.abs(cd.T - cf.T))))
            compared += 1
    assert compared >= 150, compared
    assert worst < 1e-3, worst


def test_null_pointers_are_refused(seed_spec, c_libraries):
    import ctypes

    c = CController(seed_spec, c_libraries[("seed", "double")])
    status = c._step(None, ctypes.byref(c.params), None, None, 1e-3, None)
    assert status == 4
    assert c._init(None, None, None, None) == 4
    p = parameter_vector_default(seed_spec)
    # ... energy_guard, flywheel_update, energy_refill, h_max, tension_distribution, the field's 5
    assert len(p) == 4 + 2 * seed_spec.nt + 5 + 5


def test_build_accepts_relative_paths(tmp_path, monkeypatch, seed_spec, seed_controller):
    from pvfc.codegen.cbuild import build_shared
    from pvfc.codegen.generate import write_files

    monkeypatch.chdir(tmp_path)
    write_files(render_controller(seed_spec, seed_controller), tmp_path / "src")
    (tmp_path / "out").mkdir()
    lib = build_shared(seed_spec, "src", "out/libctl.so")
    assert lib.is_absolute() and lib.exists()
    assert CController(seed_spec, lib).init(start_configuration(seed_spec), np.zeros(2)) == 0


HYGIENE = ("-Wdouble-promotion", "-Wconversion", "-Wshadow", "-Wcast-qual")


@pytest.mark.parametrize("robot", BUILDS)
@pytest.mark.parametrize("precision", ["double", "float"])
def test_generated_c_is_clean_under_the_embedded_warning_set(robot, precision, c_libraries, tmp_path):
    """Float literals in float builds: nothing promotes to double, no implicit narrowing, no shadowing."""
    from pvfc.codegen.cbuild import STRICT_FLAGS

    src = c_libraries[(robot, "src")]
    defines = [f"-D{robot.upper()}_USE_FLOAT"] if precision == "float" else []
    for name in (f"{robot}_pvfc.c", f"{robot}_casadi.c"):
        proc = subprocess.run(["cc", *STRICT_FLAGS, *HYGIENE, *defines, "-c", str(src / name), "-o",
                               str(tmp_path / "x.o")], capture_output=True, text=True, check=False)
        assert proc.returncode == 0 and not proc.stderr.strip(), proc.stderr[:2000]


def test_two_robots_in_one_translation_unit(c_libraries, tmp_path):
    """The public headers define only <robot>_-prefixed names: two controllers share a source file."""
    from pvfc.codegen.cbuild import STRICT_FLAGS

    main_c = tmp_path / "both.c"
    main_c.write_text('#include "seed_pvfc.h"\n#include "arm3c8_pvfc.h"\n'
                      "int main(void) {\n    seed_params a;\n    arm3c8_params b;\n"
                      "    seed_params_default(&a);\n    arm3c8_params_default(&b);\n"
                      "    return (SEED_NT == 6 && ARM3C8_NT == 8 && a.Ebar > 0 && b.Ebar > 0) ? 0 : 1;\n}\n")
    sources = [str(main_c)] + [str(p) for robot in ("seed", "arm3c8") for p in c_libraries[(robot, "src")].glob("*.c")]
    includes = [f"-I{c_libraries[(robot, 'src')]}" for robot in ("seed", "arm3c8")]
    exe = tmp_path / "both"
    proc = subprocess.run(["cc", *STRICT_FLAGS, *HYGIENE, *includes, *sources, "-o", str(exe), "-lm"],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0 and not proc.stderr.strip(), proc.stderr[:2000]
    assert subprocess.run([str(exe)], check=False).returncode == 0


@pytest.mark.parametrize("robot", BUILDS)
def test_the_hot_path_step_is_step_all_without_the_diagnostics(robot, specs, c_libraries):
    """<robot>_pvfc_step leaves the diagnostic intervals (gamma_min, gamma_max, gamma_paper, gamma_ball) empty and
    is otherwise <robot>_pvfc_step_all, bit for bit, state included."""
    spec = specs[robot]
    full, lean = (CController(spec, c_libraries[(robot, "double")]) for _ in range(2))
    rng = np.random.default_rng(31)
    for q, dq, qf, p in random_states(spec, rng, 200):
        for c in (full, lean):
            c.set_parameter_vector(p)
            c.state.qf[:] = list(qf)
            c.state.Ef = -1.0
            c.state.ready = 1.0
        s_full, s_lean = full.step(q, dq, 1e-3), lean.step(q, dq, 1e-3, diagnostics=False)
        assert s_full == s_lean
        a, b = _c_outputs(full), _c_outputs(lean)
        for key in a:
            if key in ("gamma_paper", "gamma_ball"):
                assert list(b[key]) == [1e30, -1e30]
            elif key in ("gamma_min", "gamma_max"):
                assert list(b[key]) == [1e30 if key == "gamma_min" else -1e30]
            else:
                assert np.array_equal(a[key], b[key]), key


# One of the C API's static helpers of q and the state's structure array (<robot>_<helper>), exported for a test
HELPER_HARNESS = """#include "{name}_pvfc.c"
void {name}_test_{helper}(const {name}_real *q, casadi_real *structure);
void {name}_test_{helper}(const {name}_real *q, casadi_real *structure) {{
    casadi_int iw[{NAME}_STEP_IW];
    casadi_real w[{NAME}_STEP_W];
    {name}_{helper}(q, structure, iw, w);
}}
"""


def _helper(robot: str, helper: str, c_libraries, tmp_path):
    """<robot>_<helper>(q, structure) of the generated C, callable with ctypes arrays."""
    import ctypes

    from pvfc.codegen.cbuild import compile_shared

    src = c_libraries[(robot, "src")]
    harness = tmp_path / f"harness_{helper}.c"
    harness.write_text(HELPER_HARNESS.format(name=robot, NAME=robot.upper(), helper=helper), encoding="utf-8")
    lib = ctypes.CDLL(str(compile_shared([harness.name, str(src / f"{robot}_casadi.c")], tmp_path / f"lib{helper}.so",
                                         tmp_path, f"the {helper} harness", flags=("-I", str(src)))))
    return getattr(lib, f"{robot}_test_{helper}")


# The platform's basis in C: A A^T a cable at a time, the basis kernel, W a cable at a time, then the basis a column
# at a time at the fixed pivots and, where their basis is not orthonormal, at the largest residual diagonal's (the
# basis helper's second pass, which random states rarely reach: A is given here with a fixed pivot's cable in A's row
# space, so that pass runs on every third draw)


def test_the_c_basis_equals_the_one_graph_basis_at_fixed_and_chosen_pivots(specs, controllers, c_libraries,
                                                                               tmp_path):
    import ctypes

    import casadi as ca

    from pvfc.modeling import controller as ctl_mod
    from pvfc.modeling import distribution as ds
    from pvfc.modeling import tension as tn

    spec, ctl = specs["spatial8"], controllers["spatial8"]
    m, n, r = spec.nq, spec.nt, spec.nt - spec.nq
    nk, ns = m * n, itf.structure_size(spec)
    basis = _helper("spatial8", "basis", c_libraries, tmp_path)
    # the reference: A's basis and the safe tension's terms in one graph (distribution_basis, safe_basis), as the
    # structure kernel composes them for the kernels' CasADi step
    A = ca.SX.sym("A", m, n)
    tt = tn.structure_terms(A, S=tn.gram_by_cables(A))
    N = ctl_mod.distribution_basis(A, tt, ctl.distribution_plan)
    extra = ctl_mod.structure_vector(A, ctl_mod.safe_basis(N, A, tt, ctl.model.g))
    ref = ca.Function("ref", [ctl.model.q, A], [extra[nk:], ca.vertcat(*ds.basis_diagonal(tt.W))])
    order = ctl.distribution_plan.order
    rng = np.random.default_rng(20261221)
    q = np.asarray(start_configuration(spec), dtype=float)
    worst, collapsed = 0.0, 0
    for trial in range(300):
        An = rng.normal(size=(m, n))
        if trial % 3 == 0:  # cable order[0] along a row of A: its residual diagonal is 0, its column of P too
            An[0, :] = 0.0
            An[0, order[0]] = 1.0
        want, d0 = (np.array(x).ravel() for x in ref(q, An))
        collapsed += bool(d0[order[0]] < 1e-9)
        structure = (ctypes.c_double * itf.Port("s", "nsw", "", "").dim(spec))()
        structure[:nk] = list(An.ravel(order="F"))
        basis((ctypes.c_double * m)(*q), structure)
        got = np.array(structure[nk:ns])
        worst = max(worst, float(np.max(np.abs(got - want))))
        Nc = got[:n * r].reshape((n, r), order="F")
        assert np.allclose(Nc.T @ Nc, np.eye(r), atol=1e-9) and np.allclose(An @ Nc, 0.0, atol=1e-9), trial
    assert collapsed == 100, collapsed
    assert worst <= 1e-12, worst


# A platform's A in C: the pose kernel, then one cable's column kernel over the spec's table of body points and anchors
@pytest.mark.parametrize("robot", ["planar4", "spatial8"])
def test_the_c_matrix_a_cable_at_a_time_equals_the_models_A(robot, specs, controllers, c_libraries, tmp_path):
    """The matrix helper's A (a cable's column kernel over the geometry table) is the model's A on random poses,
    angles far from the start included, to round-off (the table holds the constants the straight-line A folds)."""
    import ctypes

    import casadi as ca

    spec, ctl = specs[robot], controllers[robot]
    assert "cable_column" in ctl.kernels
    matrix = _helper(robot, "matrix", c_libraries, tmp_path)
    A_fn = ca.Function("A", [ctl.model.q], [ctl.model.A])
    rng = np.random.default_rng(20261221)
    q0 = np.asarray(start_configuration(spec), dtype=float)
    m, n = spec.nq, spec.nt
    worst = 0.0
    for _ in range(200):
        q = q0 + rng.normal(scale=0.5, size=m)
        structure = (ctypes.c_double * itf.Port("s", "nsw", "", "").dim(spec))()
        matrix((ctypes.c_double * m)(*q), structure)
        got = np.array(structure[:m * n]).reshape((m, n), order="F")
        worst = max(worst, float(np.max(np.abs(got - np.array(A_fn(q))))))
    assert worst <= 1e-14, worst


def test_a_serial_arm_whose_structure_holds_a_basis_equals_casadi(build_cache, tmp_path):
    """A serial arm with more cables than joints but fewer than twice as many (3 joints, 5 cables) distributes in a
    basis, as a platform does, with its A from the matrix kernel (no per-cable geometry): it generates, compiles
    and its C step is CasADi's on the random states."""
    from pvfc.modeling import interface as itf_mod
    from pvfc.modeling.controller import Controller
    from pvfc.modeling.spec import load_spec

    spec = load_spec(REPO / "tests" / "data" / "specs" / "arm3c5.toml")
    assert spec.kind == "serial" and itf_mod.has_basis(spec)
    ctl = Controller(spec)
    assert "matrix" in ctl.kernels and "pose" not in ctl.kernels
    lib = _library(build_cache, spec, render_controller(spec, ctl), BuildOptions(), "arm3c5")
    _step_equals_casadi_on_random_states(spec, ctl, lib)
