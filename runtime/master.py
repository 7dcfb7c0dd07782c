"""The co-simulation master: controller at the control period h with zero-order hold, plant over each period.

Order per sample k: the sensors read the plant's true state at t_k (ideal sensors: the state itself); the
controller gets the measured q, dq and gives T for [t_k, t_k + h]; the actuators turn the command into the
applied tension (ideal: the command); the plant steps over [t_k, t_k + h] with it held; the controller
steps. One more sample at the final time records the outputs there (no step follows), so every signal has
n_steps + 1 rows at t_k = k h.

A run is cut into chunks of consecutive samples handed to a callback, so a long run needs memory for one
chunk only. Two steppers produce the chunks: `PyLoop` (any backend and plant, one Python iteration per
sample) and `runtime.cloop.CLoop` (the compiled plant, the whole chunk in one C call).
"""
from __future__ import annotations

import ctypes
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from .backends import ControllerBackend
from .plants import PlantStepper
from .sensing import IoModel


@dataclass
class Chunk:
    """Samples k0 .. k0 + len(t) - 1 of a run."""
    k0: int
    t: np.ndarray
    q: np.ndarray                      # true state
    dq: np.ndarray
    outputs: dict[str, np.ndarray]     # controller outputs, by interface port name
    signals: dict[str, np.ndarray] | None = None  # raw signal-function values when the stepper computed them
    q_meas: np.ndarray | None = None   # what the controller saw (with a sensor model)
    dq_meas: np.ndarray | None = None


class ChunkStepper(Protocol):
    init_status: int

    def run(self, k0: int, n: int, last: bool) -> Chunk: ...

    def close(self) -> None: ...


def _doubles(address: int, n: int) -> np.ndarray:
    return np.ctypeslib.as_array((ctypes.c_double * n).from_address(address))


class PyLoop:
    """One Python iteration per sample over a backend, a plant stepper and an optional sensing model."""

    def __init__(self, backend: ControllerBackend, plant: PlantStepper, q0, dq0, p, h: float, wall,
                 rows: int, io: IoModel | None = None):
        q0, dq0 = np.asarray(q0, dtype=float), np.asarray(dq0, dtype=float)
        self.m = q0.size
        self.backend, self.plant, self.io, self.h = backend, plant, io, float(h)
        self.x = np.concatenate([q0, dq0])                    # the plant's true state
        self.x_meas = self.x.copy() if io else self.x         # what the controller reads
        self.states = np.zeros((rows, 2 * self.m))
        self.meas = np.zeros((rows, 2 * self.m)) if io else None
        if io:
            io.sense(self.x, self.x_meas)  # the first sample's measurement also starts the controller
        self.init_status = backend.start(self.x_meas, np.asarray(p, dtype=float), h, rows)
        self._T_cmd = _doubles(backend.T_address, plant_nt(plant))
        self._T_app = np.zeros(self._T_cmd.size) if io else None
        T_address = self._T_app.ctypes.data if io else backend.T_address
        plant.start(self.x, T_address, h, np.asarray(wall, dtype=float))
        self._first = True

    def run(self, k0: int, n: int, last: bool) -> Chunk:
        backend, plant, io, x, h = self.backend, self.plant, self.io, self.x, self.h
        for row in range(n):
            k = k0 + row
            if io and not self._first:
                io.sense(x, self.x_meas)
            self._first = False
            backend.sample(row)
            self.states[row] = x
            if io:
                self.meas[row] = self.x_meas
            if last and row == n - 1:
                break
            if io:
                io.actuate(self._T_cmd, self._T_app)
            plant.step()
            backend.advance(k * h, h)
        m = self.m
        st = self.states[:n]
        meas = self.meas[:n] if io else None
        return Chunk(k0=k0, t=(k0 + np.arange(n)) * h, q=st[:, :m].copy(), dq=st[:, m:].copy(),
                     outputs=backend.take(n), q_meas=None if meas is None else meas[:, :m].copy(),
                     dq_meas=None if meas is None else meas[:, m:].copy())

    def close(self) -> None:
        self.backend.close()
        self.plant.close()


def plant_nt(plant: PlantStepper) -> int:
    return plant.spec.nt  # type: ignore[attr-defined]


def run_chunks(stepper: ChunkStepper, n_steps: int, chunk: int, on_chunk: Callable[[Chunk], None],
               progress: Callable[[int], None] | None = None) -> float:
    """Run n_steps periods (n_steps + 1 samples) in chunks of at most `chunk` samples; returns the wall
    time spent stepping (the callbacks excluded)."""
    total, k, spent = n_steps + 1, 0, 0.0
    while k < total:
        n = min(chunk, total - k)
        t0 = time.perf_counter()
        data = stepper.run(k, n, last=k + n == total)
        spent += time.perf_counter() - t0
        on_chunk(data)
        if progress is not None:
            progress(min(n, n_steps - k) if k < n_steps else 0)
        k += n
    return spent


@dataclass
class Trace:
    """Raw closed-loop signals, one row per sample t_k = k h, k = 0..n_steps (a whole run in memory)."""
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    outputs: dict[str, np.ndarray]      # backend records, by interface port name
    p: np.ndarray                       # controller parameter vector used
    wall: np.ndarray                    # plant wall vector used
    h: float
    init_status: int
    backend: str
    plant: str
    wall_time: float = 0.0              # s spent in the loop (for the bench, never asserted)
    extra: dict = field(default_factory=dict)

    @property
    def T(self) -> np.ndarray:
        return self.outputs["T"]


def concat(chunks: list[Chunk]) -> Chunk:
    outputs = {key: np.concatenate([c.outputs[key] for c in chunks]) for key in chunks[0].outputs}
    return Chunk(k0=0, t=np.concatenate([c.t for c in chunks]), q=np.concatenate([c.q for c in chunks]),
                 dq=np.concatenate([c.dq for c in chunks]), outputs=outputs)


def run_loop(backend: ControllerBackend, plant: PlantStepper, q0, dq0, p, h: float, n_steps: int,
             wall, progress=None, io: IoModel | None = None) -> Trace:
    """Run n_steps periods from (q0, dq0) with the Python loop, keeping every sample."""
    chunks: list[Chunk] = []
    stepper = PyLoop(backend, plant, q0, dq0, p, h, wall, n_steps + 1, io)
    wall_time = run_chunks(stepper, n_steps, n_steps + 1, chunks.append, progress)
    whole = concat(chunks)
    return Trace(t=whole.t, q=whole.q, dq=whole.dq, outputs=whole.outputs, p=np.asarray(p, dtype=float),
                 wall=np.asarray(wall, dtype=float), h=h, init_status=stepper.init_status, backend=backend.name,
                 plant=plant.name, wall_time=wall_time)
