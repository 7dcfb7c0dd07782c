"""One scenario end to end: build (cached), co-simulate, derive signals, metrics and verdicts."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pvfc.buildcache import default_cache_dir
from pvfc.modeling import interface as itf
from pvfc.modeling.spec import RobotSpec, SpecError

from .analysis import Analyzer
from .backends import CBackend, ControllerBackend, FMUBackend
from .build import PlantOptions, bench_library, controller_library, fmu_archive, plant_library
from .cloop import CLoop
from .master import Chunk, PyLoop, Trace, run_chunks, run_loop
from .metrics import compute_metrics
from .plants import CasadiPlant, CompiledPlant, FMUPlant, PlantStepper
from .scenario import Scenario
from .sensing import IoModel, io_library
from .streaming import StreamingMetrics
from .verdicts import evaluate

BACKENDS = ("c", "fmu")
PLANTS = ("c", "casadi", "fmu")


@dataclass(frozen=True)
class RunOptions:
    backend: str = "c"          # controller: generated C through ctypes, or the controller FMU through fmpy
    plant: str = "c"            # plant RK4: compiled C (fast), CasADi in process, or the plant FMU
    build_dir: Path = field(default_factory=default_cache_dir)  # the build cache
    cc: str = "cc"
    fmu_path: Path | None = None  # controller FMU; built into build_dir when None
    record_every: int | None = None  # keep every N-th sample for CSV and plots (None: auto, see record_stride)
    chunk: int = 20000          # samples per chunk of a streamed run


# A run keeps every sample for its CSV and plots up to this many samples, then every N-th (and every sample
# of its first HEAD_SECONDS).
RECORD_LIMIT = 20001
HEAD_SECONDS = 0.1


def record_stride(n_samples: int, record_every: int | None) -> int:
    if record_every is not None:
        return record_every
    return max(1, math.ceil(n_samples / RECORD_LIMIT))


@dataclass
class ScenarioResult:
    scenario: Scenario
    signals: dict[str, np.ndarray]   # every record_every-th sample, every sample of the first 0.1 s, the last
    metrics: dict
    verdicts: list[dict]
    p: np.ndarray
    wall: np.ndarray
    init_status: int
    record_every: int = 1
    tolerances: dict[str, float] = field(default_factory=dict)  # the verdicts' tolerances at this run's scale

    @property
    def passed(self) -> bool:
        return all(v["ok"] for v in self.verdicts)


# Signals kept for CSV and plots (every controller output port, the derived signals, what the sensors
# gave); the rest of a chunk is only reduced into the metrics.
def kept_signals() -> tuple[str, ...]:
    return ("t", "q", "dq", *(p.name for p in itf.output_ports()), "x", "y", "z", "E_robot", "E_wall", "E_stored",
            "E_removed_total", "path_distance", "alignment", "V", "q_meas", "dq_meas")


class Collector:
    """Turns chunks into signals, feeds the streaming metrics and keeps the thinned samples."""

    def __init__(self, analyzer: Analyzer, p: np.ndarray, wall: np.ndarray, n_samples: int, stride: int,
                 metrics: StreamingMetrics):
        self.analyzer, self.p, self.wall = analyzer, p, wall
        self.n_samples, self.stride, self.metrics = n_samples, stride, metrics
        self.removed = 0.0
        self.parts: list[dict[str, np.ndarray]] = []

    def __call__(self, chunk: Chunk) -> None:
        if chunk.signals is not None:
            r = chunk.signals
            sig = Analyzer.assemble(chunk.t, chunk.q, chunk.dq, chunk.outputs, r["x"], r["E_robot"], r["E_wall"],
                                    r["V"].reshape(chunk.t.size, -1), r["path_distance"])
        else:
            sig = self.analyzer.chunk_signals(chunk.t, chunk.q, chunk.dq, chunk.outputs, self.p, self.wall)
        sig["E_removed_total"] = self.removed + np.cumsum(sig["E_removed"])
        self.removed = float(sig["E_removed_total"][-1])
        if chunk.q_meas is not None:
            sig["q_meas"], sig["dq_meas"] = chunk.q_meas, chunk.dq_meas
        xr, yr = self.analyzer.revolution_xy(self.p, chunk.q, sig["x"], sig["y"])
        self.metrics.update({**sig, "x": xr, "y": yr})
        k = chunk.k0 + np.arange(chunk.t.size)
        # every stride-th sample, the last, and every sample of the start (the gamma plot's zoom)
        keep = (k % self.stride == 0) | (k == self.n_samples - 1) | (chunk.t <= HEAD_SECONDS + 1e-12)
        self.parts.append({key: sig[key][keep] for key in kept_signals() if key in sig})

    def signals(self) -> dict[str, np.ndarray]:
        return {key: np.concatenate([part[key] for part in self.parts]) for key in self.parts[0]}


class Runner:
    """Builds the libraries of one spec once and runs any number of scenarios with them."""

    def __init__(self, spec: RobotSpec, options: RunOptions = RunOptions()):
        if options.backend not in BACKENDS:
            raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {options.backend!r}")
        if options.plant not in PLANTS:
            raise ValueError(f"plant must be one of {', '.join(PLANTS)}, got {options.plant!r}")
        self.spec = spec
        self.options = options
        self.analyzer = Analyzer(spec)
        self._controller_lib: Path | None = None
        self._fmu: Path | None = options.fmu_path
        self._plant_libs: dict[tuple, Path] = {}
        self._plant_fmu: Path | None = None
        self._bench_lib: Path | None = None
        self._io_lib: Path | None = None

    def controller_backend(self) -> ControllerBackend:
        o = self.options
        if o.backend == "fmu":
            if self._fmu is None:
                self._fmu = fmu_archive(self.spec, o.build_dir, plant=False, cc=o.cc)
            return FMUBackend(self.spec, self._fmu)
        if self._controller_lib is None:
            self._controller_lib = controller_library(self.spec, o.build_dir, o.cc)
        return CBackend(self.spec, self._controller_lib)

    def plant_lib(self, scenario: Scenario) -> Path:
        plant_spec = scenario.plant_spec(self.spec)
        key = (scenario.plant_substeps, plant_spec)
        if key not in self._plant_libs:
            self._plant_libs[key] = plant_library(self.spec, self.options.build_dir,
                                                  PlantOptions(scenario.plant_substeps), self.options.cc,
                                                  plant_spec=None if plant_spec == self.spec else plant_spec)
        return self._plant_libs[key]

    def plant_stepper(self, scenario: Scenario) -> PlantStepper:
        o = self.options
        if o.plant != "c" and scenario.mismatch is not None:
            raise SpecError(f"scenario.{scenario.name}.plant: a plant that differs from the controller's model "
                            f"needs the compiled plant (--plant c)")
        if o.plant == "casadi":
            return CasadiPlant(self.spec, scenario.plant_substeps, self.analyzer.controller.model)
        if o.plant == "fmu":
            if self._plant_fmu is None:
                self._plant_fmu = fmu_archive(self.spec, o.build_dir, plant=True, cc=o.cc)
            return FMUPlant(self.spec, self._plant_fmu, scenario.plant_substeps)
        return CompiledPlant(self.spec, self.plant_lib(scenario))

    def io_model(self, scenario: Scenario) -> IoModel | None:
        if scenario.ideal_io:
            return None
        if self._io_lib is None:
            self._io_lib = io_library(self.options.build_dir, self.options.cc)
        return IoModel(self._io_lib, self.spec.nq, self.spec.nt, scenario.period, scenario.sensing,
                       scenario.actuation, scenario.seed)

    def prepare(self, scenarios: list[Scenario]) -> None:
        """Build (or find in the cache) every library and FMU the scenarios need, before timing anything."""
        self.controller_backend().close()
        for sc in scenarios:
            self.plant_stepper(sc).close()
        if self.options.plant == "c":
            self._bench()
        if any(not sc.ideal_io for sc in scenarios):
            self.io_model(next(sc for sc in scenarios if not sc.ideal_io))

    def _bench(self) -> Path:
        if self._bench_lib is None:
            self._bench_lib = bench_library(self.options.build_dir, self.options.cc)
        return self._bench_lib

    def stepper(self, scenario: Scenario, rows: int):
        """The chunk stepper of a scenario: the C master with the compiled plant, else the Python loop."""
        q0, dq0 = scenario.initial_state(self.spec)
        p, wall, h = scenario.parameter_vector(self.spec), scenario.wall_vector(), scenario.period
        backend, io = self.controller_backend(), self.io_model(scenario)
        try:
            if self.options.plant == "c":
                return CLoop(self.spec, backend, self._bench(), self.plant_lib(scenario), q0, dq0, p, h, wall,
                             rows, io)
            return PyLoop(backend, self.plant_stepper(scenario), q0, dq0, p, h, wall, rows, io)
        except BaseException:
            backend.close()
            raise

    def simulate(self, scenario: Scenario, progress=None) -> Trace:
        """The whole run in memory, by the Python loop (for tests and the bench's recorded run)."""
        q0, dq0 = scenario.initial_state(self.spec)
        backend = self.controller_backend()
        try:
            plant = self.plant_stepper(scenario)
        except BaseException:
            backend.close()
            raise
        try:
            return run_loop(backend, plant, q0, dq0, scenario.parameter_vector(self.spec), scenario.period,
                            scenario.n_steps, scenario.wall_vector(), progress, self.io_model(scenario))
        finally:
            backend.close()
            plant.close()

    def run(self, scenario: Scenario, progress=None) -> ScenarioResult:
        """Stream the scenario chunk by chunk: memory for one chunk, the tail and the kept samples."""
        a = self.analyzer if scenario.mismatch is None else Analyzer(self.spec, self.analyzer.controller,
                                                                    scenario.plant_spec(self.spec))
        p, wall = scenario.parameter_vector(self.spec), scenario.wall_vector()
        n_samples = scenario.n_steps + 1
        T_min, T_max = a.limits(p)
        metrics = StreamingMetrics(scenario.period, T_min, T_max, a.revolution_center(p), a.value(p, "gamma_nominal"),
                                   orientation=a.orientation(p))
        collector = Collector(a, p, wall, n_samples, record_stride(n_samples, self.options.record_every), metrics)
        rows = min(self.options.chunk, n_samples)
        stepper = self.stepper(scenario, rows)
        try:
            wall_time = run_chunks(stepper, scenario.n_steps, rows, collector, progress)
        finally:
            stepper.close()
        m = metrics.result()
        m["wall_time"] = wall_time
        m["real_time_factor"] = scenario.duration / wall_time if wall_time > 0 else float("inf")
        tolerances = scenario.tolerances_at(a.values(p))
        verdicts = evaluate(scenario.expect, m, tolerances.__getitem__)
        return ScenarioResult(scenario, collector.signals(), m, verdicts, p, wall, stepper.init_status,
                              collector.stride, tolerances)

    def evaluate(self, scenario: Scenario, trace: Trace) -> ScenarioResult:
        """Metrics and verdicts of a whole trace in memory (a run of `simulate`)."""
        a = self.analyzer
        sig = a.signals(trace)
        sig["E_removed_total"] = np.cumsum(sig["E_removed"])
        T_min, T_max = a.limits(trace.p)
        xr, yr = a.revolution_xy(trace.p, trace.q, sig["x"], sig["y"])
        metrics = compute_metrics({**sig, "x": xr, "y": yr}, T_min, T_max, a.revolution_center(trace.p),
                                  a.value(trace.p, "gamma_nominal"), orientation=a.orientation(trace.p))
        metrics["wall_time"] = trace.wall_time
        metrics["real_time_factor"] = scenario.duration / trace.wall_time if trace.wall_time > 0 else float("inf")
        tolerances = scenario.tolerances_at(a.values(trace.p))
        verdicts = evaluate(scenario.expect, metrics, tolerances.__getitem__)
        return ScenarioResult(scenario, sig, metrics, verdicts, trace.p, trace.wall, trace.init_status,
                              tolerances=tolerances)
