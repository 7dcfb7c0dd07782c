"""The recorded seed run every embedded check and benchmark figure is measured on.

An x86 closed loop (the generated C controller through ctypes + the CasADi RK4 plant, spec defaults:
for the seed robot gamma = 1, fixed mode, no wall) from the spec's start at rest. Its (q, dq) at every
sample are written as binary64 rows, the input format of the C drivers in bench/c/.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pvfc.buildcache import default_cache_dir
from pvfc.modeling.plant import WALL_PARAMS
from pvfc.modeling.spec import RobotSpec
from pvfc.modeling.start import start_configuration
from pvfc.modeling.variables import parameter_vector_default
from pvfc.runtime.backends import CBackend
from pvfc.runtime.build import cached_library
from pvfc.runtime.master import run_loop
from pvfc.runtime.plants import CasadiPlant


@dataclass(frozen=True)
class Trajectory:
    h: float
    q: np.ndarray        # (N, m) at each sample, before the step
    dq: np.ndarray       # (N, m)
    T: np.ndarray        # (N, n) tensions the controller returned
    tau: np.ndarray      # (N, m) = A T
    gamma: np.ndarray    # (N,)
    status: np.ndarray   # (N,) status bits
    loop_seconds: float  # wall time of the closed loop (controller + plant), for the real-time factor

    @property
    def samples(self) -> int:
        return len(self.q)

    def states(self) -> np.ndarray:
        return np.ascontiguousarray(np.hstack([self.q, self.dq]), dtype="<f8")

    def head(self, n: int) -> "Trajectory":
        return Trajectory(self.h, self.q[:n], self.dq[:n], self.T[:n], self.tau[:n], self.gamma[:n],
                          self.status[:n], self.loop_seconds * n / max(self.samples, 1))


def host_library(spec: RobotSpec, files: dict[str, str], cache_dir: Path | None = None) -> Path:
    """The controller as a host shared library (cbuild's strict build), cached by its sources."""
    return cached_library(spec, Path(cache_dir) if cache_dir is not None else default_cache_dir(), files, "pvfc")


def record_closed_loop(spec: RobotSpec, library: Path, duration: float = 10.0,
                       wall: np.ndarray | None = None) -> Trajectory:
    """Run the closed loop for `duration` seconds at the spec's period through the verify master
    (C controller `library`, CasADi RK4 plant); record every sample."""
    h = float(spec.controller.period)
    n_steps = int(round(duration / h))
    wall_vec = np.zeros(len(WALL_PARAMS)) if wall is None else np.asarray(wall, dtype=float)
    trace = run_loop(CBackend(spec, library), CasadiPlant(spec), start_configuration(spec), np.zeros(spec.nq),
                     parameter_vector_default(spec), h, n_steps, wall_vec)
    out = trace.outputs
    # the master records the sample after the last step too; the trajectory stops at the last step
    return Trajectory(h, trace.q[:n_steps], trace.dq[:n_steps], out["T"][:n_steps], out["tau"][:n_steps],
                      out["gamma"][:n_steps], out["status"][:n_steps].astype(np.int64), trace.wall_time)


def write_states(path: Path, traj: Trajectory) -> Path:
    traj.states().tofile(path)
    return path


@dataclass(frozen=True)
class Replay:
    T: np.ndarray
    tau: np.ndarray
    gamma: np.ndarray
    status: np.ndarray


def read_replay(path: Path, spec: RobotSpec) -> Replay:
    """Parse a pvfc_replay output file: rows of T[n], tau[m], gamma, status (binary64)."""
    m, n = spec.nq, spec.nt
    data = np.fromfile(path, dtype="<f8")
    width = n + m + 2
    if data.size % width:
        raise ValueError(f"{path}: {data.size} doubles is not a whole number of {width}-wide rows")
    data = data.reshape(-1, width)
    return Replay(data[:, :n], data[:, n:n + m], data[:, n + m], data[:, n + m + 1].astype(np.int64))
