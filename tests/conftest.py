"""Shared fixtures: specs, CasADi controllers and compiled C, built once per session.

Under pytest-xdist (`make test` runs two workers) every worker has its own session; the compiled artefacts
go to one build cache all workers share (pvfc.buildcache: keyed on the sources, the compiler and the flags,
process-safe), so each is compiled once per run, not once per worker."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from pvfc.buildcache import cached_directory
from pvfc.codegen.cbuild import BuildOptions, build_shared
from pvfc.codegen.generate import render_controller, write_files
from pvfc.modeling.controller import Controller
from pvfc.modeling.spec import coordinates, load_spec
from pvfc.modeling.variables import parameter_slices, parameter_vector_default

ROBOTS = ("seed", "arm3c8")  # serial arms, their C committed under generated/
PARALLEL_ROBOTS = ("pointmass4", "planar4", "spatial8")  # parallel robots under gravity
ALL_ROBOTS = ROBOTS + PARALLEL_ROBOTS
# shipped robots built without the null-space search (controller.tension_distribution = "paper_only"), under
# their own names: the C and kernel tests that hold for every build run on them too
PAPER_ONLY_ROBOTS = {"seed_paper": "seed", "spatial8_paper": "spatial8"}
BUILDS = ALL_ROBOTS + tuple(PAPER_ONLY_ROBOTS)
REPO = Path(__file__).resolve().parents[1]


def paper_only(name: str, base: str):
    """The shipped robot `base` as the spec with tension_distribution = "paper_only" would read, named `name`."""
    spec = load_spec(base)
    return replace(spec, name=name, controller=replace(spec.controller, tension_distribution="paper_only"))


@pytest.fixture(scope="session")
def specs():
    return {**{name: load_spec(name) for name in ALL_ROBOTS},
            **{name: paper_only(name, base) for name, base in PAPER_ONLY_ROBOTS.items()}}


@pytest.fixture(scope="session")
def controllers(specs):
    return {name: Controller(spec) for name, spec in specs.items()}


@pytest.fixture(scope="session")
def seed_spec(specs):
    return specs["seed"]


@pytest.fixture(scope="session")
def seed_controller(controllers):
    return controllers["seed"]


def shared_directory(tmp_path_factory, name: str) -> Path:
    """A directory of this test run that every xdist worker sees (a worker's base temp is a folder of the
    run's); without xdist, one of the session's."""
    import os

    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent
    path = base / name
    path.mkdir(exist_ok=True)
    return path


@pytest.fixture(scope="session")
def build_cache(tmp_path_factory) -> Path:
    """The run's build cache, shared by the xdist workers."""
    return shared_directory(tmp_path_factory, "pvfc_build_cache")


@pytest.fixture(scope="session")
def runtime_build_dir(build_cache) -> Path:
    """The --build-dir of the runtime and CLI tests: one for the whole run, so libraries are built once."""
    return build_cache


@pytest.fixture(scope="session")
def seed_fmus(seed_spec, build_cache):
    """{(plant, fmi_version): path} of the seed's four FMUs, built once for the FMU test modules (read
    only: a test that changes an FMU copies it first)."""
    from pvfc.buildcache import cache_key
    from pvfc.fmu.build import build_fmu
    from pvfc.fmu.render import render_fmu

    fmus = {}
    for plant in (False, True):
        for v in (2, 3):
            key = cache_key(render_fmu(seed_spec, v, plant), "test fmu", Path(__file__).read_text())

            def make(work: Path, plant: bool = plant, v: int = v) -> None:
                build_fmu(seed_spec, work, fmi_version=v, plant=plant)

            entry = cached_directory(build_cache, f"test_fmu_{key}", make)
            (fmus[(plant, v)],) = sorted(entry.glob("*.fmu"))
    return fmus


@pytest.fixture(scope="session")
def seed_sources(seed_spec, seed_controller):
    """The seed controller's generated C sources and headers, {name: text}."""
    return {k: v for k, v in render_controller(seed_spec, seed_controller).items() if k.endswith((".c", ".h"))}


def need(*tools: str) -> None:
    """Skip unless every tool is on PATH (.ci/run installs the cross toolchains, qemu and valgrind)."""
    import shutil

    missing = [t for t in tools if shutil.which(t) is None]
    if missing:
        pytest.skip(f"{', '.join(missing)} not installed (.ci/run installs the cross toolchains, qemu-user and "
                    f"qemu-system-arm)")


@pytest.fixture(scope="session")
def c_libraries(build_cache, specs, controllers):
    """{(robot, precision): path of the shared library built from freshly rendered sources; (robot, "src"):
    their directory}. Read only: the entries live in the run's shared build cache."""
    import os

    from pvfc.runtime.build import build_key

    jobs = []
    for name, spec in specs.items():
        files = render_controller(spec, controllers[name])
        for precision in ("double", "float"):
            options = BuildOptions(use_float=precision == "float")
            jobs.append((name, precision, spec, files, options,
                         f"test_c_{name}_{precision}_{build_key(files, options, 'test c')}"))
    # one entry per library, and the second xdist worker takes them in the other order: the two workers
    # build different libraries side by side instead of one waiting for the other's
    if os.environ.get("PYTEST_XDIST_WORKER", "gw0") != "gw0":
        jobs.reverse()
    libs = {}
    for name, precision, spec, files, options, entry in jobs:
        def make(work: Path, spec=spec, files=files, options=options) -> None:
            write_files(files, work)
            build_shared(spec, work, work / "libctl.so", options)

        directory = cached_directory(build_cache, entry, make)
        libs[(name, precision)] = directory / "libctl.so"
        if precision == "double":
            libs[(name, "src")] = directory
    return libs


def random_states(spec, rng: np.random.Generator, count: int, *, speed: float = 1.0):
    """Seeded random (q, dq, qf, p) around the spec's workspace: angles anywhere (a parallel robot: within
    0.4 m of its start, angles within 0.6 rad of it), moderate speeds, parameters perturbed around their
    defaults (gamma both signs of mode)."""
    from pvfc.modeling.start import start_configuration

    p0 = np.array(parameter_vector_default(spec))
    slices = parameter_slices(spec)
    out = []
    q_start = start_configuration(spec)
    spread = np.array([0.4 if unit == "m" else 0.6 for _, unit in coordinates(spec)])
    for _ in range(count):
        if spec.parallel:
            q = q_start + rng.uniform(-1.0, 1.0, spec.nq) * spread
        else:
            q = rng.uniform(-np.pi, np.pi, spec.nq)
        dq = rng.normal(0.0, speed, spec.nq)
        qf = rng.normal(0.5, 0.3, spec.nf)
        p = p0.copy()
        p[0] = rng.uniform(0.0, 6.0)          # gamma_nominal
        p[1] = float(rng.integers(0, 2))      # gamma_mode
        p[2] = p0[2] * rng.uniform(0.8, 3.0)  # Ebar
        p[slices["energy_guard"]] = float(rng.integers(0, 2))
        p[slices["flywheel_update"]] = float(rng.integers(0, 2))
        null_space = float(rng.random() < 0.75)  # mostly the default, the whole null space
        if "tension_distribution" in slices:  # not in a build without the search ("paper_only")
            p[slices["tension_distribution"]] = null_space
        out.append((q, dq, qf, p))
    return out


def step_inputs(spec, fns, rng: np.random.Generator, q, dq, qf, p, wild: bool = False) -> dict:
    """The step's inputs at a random state (q, dq, qf, p from random_states; fns: the model's functions): the books
    a little way back along dq or none, a random held tension and a few invalid steps; wild: one input made NaN,
    +-Inf, huge or -0 (where SX's folding of constants could part from IEEE arithmetic)."""
    kw = dict(q=q, dq=dq, qf=qf, Ef=float(rng.choice([-1.0, rng.uniform(0.0, 2.0)])),
              l_prev=np.array(fns["lengths"](q - 1e-3 * dq)).ravel(), U_prev=float(fns["potential"](q - 1e-3 * dq)),
              T_hold=rng.uniform(0.0, 5.0, spec.nt), h=float(rng.choice([1e-3, 1e-3, 1e-3, -1.0])), p=p.copy())
    if wild:
        key = str(rng.choice(["q", "dq", "qf", "T_hold", "l_prev", "p", "h", "Ef"]))
        value = float(rng.choice([np.nan, np.inf, -np.inf, 1e300, -0.0]))
        if np.ndim(kw[key]) == 0:
            kw[key] = value
        else:
            kw[key] = np.array(kw[key], dtype=float)
            kw[key][rng.integers(0, kw[key].size)] = value
    return kw


# `make test-fast` (-m "not slow") skips these: modules that build FMUs, firmware images or run the CLI end to
# end, and single tests of more than about a second (long closed-loop runs, whole design checks).
_SLOW_MODULES = {"test_fmu.py", "test_fmu_cli.py", "test_verify.py", "test_embedded.py", "test_bench.py",
                 "test_cli_generate.py", "test_hardening.py", "test_workspace.py", "test_m4_emulation.py"}
_SLOW_TESTS = {"test_guarded_run_never_exceeds_ebar_and_the_papers_law_gains_energy",
               "test_wall_run_stays_below_its_running_minimum", "test_realistic_runs_do_not_gain_energy",
               "test_ellipse_robot_passes_the_design_check_and_its_c_equals_casadi",
               "test_arm3c8_scenarios_reach_their_verdicts", "test_fmu_of_another_robot_is_refused",
               "test_fmu_backend_equals_c_backend", "test_start_outside_the_band_is_refused",
               "test_seed_design_numbers", "test_lost_wrench_closure_is_reported_with_where",
               "test_a_cable_of_zero_length_at_the_start_is_refused_by_the_design_check",
               "test_a_start_at_a_singularity_says_so", "test_c_master_equals_the_python_loop_with_sensors",
               "test_tutorial_robot_passes_its_design_check", "test_a_new_port_reaches_every_layer"}


def _uses_a_module_fixture(item) -> bool:
    """A module-scoped fixture, or a session-scoped one its own module defines (an expensive one kept for the
    run, which another worker would compute again)."""
    defs = getattr(getattr(item, "_fixtureinfo", None), "name2fixturedefs", {})
    here = item.path.name
    return any(fd.scope == "module" or (fd.scope == "session" and here in (fd.baseid or ""))
               for fds in defs.values() for fd in fds)


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.path.name in _SLOW_MODULES or item.originalname in _SLOW_TESTS:
            item.add_marker(pytest.mark.slow)
        # `--dist loadgroup`: the tests sharing a module-scoped fixture (an FMU, a firmware image, the bench's
        # run, a sympy oracle) run on one worker, so it is built once; the others go wherever a worker is free
        if _uses_a_module_fixture(item):
            item.add_marker(pytest.mark.xdist_group(item.path.stem))
