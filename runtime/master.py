"""The co-simulation master: controller at the control period h with zero-order hold, plant over each period.

Order per sample k (DESIGN.md section 7): set q, dq at t_k; read T for [t_k, t_k + h]; step the plant over
[t_k, t_k + h] with T held; step the controller. One more sample at the final time records the outputs
there (no step follows), so every signal has n_steps + 1 rows at t_k = k h.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .backends import ControllerBackend
from .plants import PlantStepper


@dataclass
class Trace:
    """Raw closed-loop signals, one row per sample t_k = k h, k = 0..n_steps."""
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    outputs: dict[str, np.ndarray]      # backend records: T, tau, gamma, gamma_min, gamma_max, E_aug, status, ...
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


def run_loop(backend: ControllerBackend, plant: PlantStepper, q0, dq0, p, h: float, n_steps: int,
             wall, progress=None) -> Trace:
    """Run n_steps periods from (q0, dq0). `progress`, if given, is called with a count of steps done."""
    q0, dq0 = np.asarray(q0, dtype=float), np.asarray(dq0, dtype=float)
    m = q0.size
    x = np.concatenate([q0, dq0])           # the one state buffer both sides point into
    states = np.zeros((n_steps + 1, 2 * m))
    p = np.asarray(p, dtype=float)
    init_status = backend.start(x, p, h, n_steps + 1)
    plant.start(x, backend.T_address, h, np.asarray(wall, dtype=float))
    sample, step, advance = backend.sample, plant.step, backend.advance
    chunk = 500
    t0 = time.perf_counter()
    for k in range(n_steps):
        t = k * h
        sample(k)
        states[k] = x
        step()
        advance(t, h)
        if progress is not None and (k + 1) % chunk == 0:
            progress(chunk)
    sample(n_steps)
    states[n_steps] = x
    wall_time = time.perf_counter() - t0
    if progress is not None and n_steps % chunk:
        progress(n_steps % chunk)
    return Trace(t=np.arange(n_steps + 1) * h, q=states[:, :m].copy(), dq=states[:, m:].copy(),
                 outputs=backend.finish(), p=p, wall=np.asarray(wall, dtype=float), h=h,
                 init_status=init_status, backend=backend.name, plant=plant.name, wall_time=wall_time)
