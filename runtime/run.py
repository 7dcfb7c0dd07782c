"""One scenario end to end: build (cached), co-simulate, derive signals, metrics and verdicts."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pvfc.modeling.spec import RobotSpec

from .analysis import Analyzer
from .backends import CBackend, ControllerBackend, FMUBackend
from .build import PlantOptions, controller_library, fmu_archive, plant_library
from .master import Trace, run_loop
from .metrics import compute_metrics
from .plants import CasadiPlant, CompiledPlant, FMUPlant, PlantStepper
from .scenario import Scenario
from .verdicts import evaluate

BACKENDS = ("c", "fmu")
PLANTS = ("c", "casadi", "fmu")


@dataclass(frozen=True)
class RunOptions:
    backend: str = "c"          # controller: generated C through ctypes, or the controller FMU through fmpy
    plant: str = "c"            # plant RK4: compiled C (fast), CasADi in process, or the plant FMU
    build_dir: Path = Path("build/verify/_build")
    cc: str = "cc"
    fmu_path: Path | None = None  # controller FMU; built into build_dir when None


@dataclass
class ScenarioResult:
    scenario: Scenario
    trace: Trace
    signals: dict[str, np.ndarray]
    metrics: dict
    verdicts: list[dict]

    @property
    def passed(self) -> bool:
        return all(v["ok"] for v in self.verdicts)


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
        self._plant_libs: dict[int, Path] = {}
        self._plant_fmu: Path | None = None

    def controller_backend(self) -> ControllerBackend:
        o = self.options
        if o.backend == "fmu":
            if self._fmu is None:
                self._fmu = fmu_archive(self.spec, o.build_dir, plant=False, cc=o.cc)
            return FMUBackend(self.spec, self._fmu)
        if self._controller_lib is None:
            self._controller_lib = controller_library(self.spec, o.build_dir, o.cc)
        return CBackend(self.spec, self._controller_lib)

    def plant_stepper(self, substeps: int) -> PlantStepper:
        o = self.options
        if o.plant == "casadi":
            return CasadiPlant(self.spec, substeps, self.analyzer.controller.model)
        if o.plant == "fmu":
            if self._plant_fmu is None:
                self._plant_fmu = fmu_archive(self.spec, o.build_dir, plant=True, cc=o.cc)
            return FMUPlant(self.spec, self._plant_fmu, substeps)
        if substeps not in self._plant_libs:
            self._plant_libs[substeps] = plant_library(self.spec, o.build_dir, PlantOptions(substeps), o.cc)
        return CompiledPlant(self.spec, self._plant_libs[substeps])

    def prepare(self, scenarios: list[Scenario]) -> None:
        """Build (or find in the cache) every library and FMU the scenarios need, before timing anything."""
        self.controller_backend().close()
        for substeps in sorted({s.plant_substeps for s in scenarios}):
            self.plant_stepper(substeps).close()

    def simulate(self, scenario: Scenario, progress=None) -> Trace:
        q0, dq0 = scenario.initial_state(self.spec)
        backend = self.controller_backend()
        plant = self.plant_stepper(scenario.plant_substeps)
        try:
            return run_loop(backend, plant, q0, dq0, scenario.parameter_vector(self.spec), scenario.period,
                            scenario.n_steps, scenario.wall_vector(), progress)
        finally:
            backend.close()
            plant.close()

    def evaluate(self, scenario: Scenario, trace: Trace) -> ScenarioResult:
        a = self.analyzer
        sig = a.signals(trace)
        T_min, T_max = a.limits(trace.p)
        center = (a.value(trace.p, "center_x"), a.value(trace.p, "center_y"))
        metrics = compute_metrics(sig, T_min, T_max, center, a.value(trace.p, "gamma_nominal"))
        metrics["wall_time"] = trace.wall_time
        metrics["real_time_factor"] = scenario.duration / trace.wall_time if trace.wall_time > 0 else float("inf")
        verdicts = evaluate(scenario.expect, metrics, scenario.tolerance)
        return ScenarioResult(scenario, trace, sig, metrics, verdicts)

    def run(self, scenario: Scenario, progress=None) -> ScenarioResult:
        return self.evaluate(scenario, self.simulate(scenario, progress))
