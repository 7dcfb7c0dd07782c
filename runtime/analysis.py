"""Post-processing of a closed-loop trace: end-effector path, energies, field alignment, gamma intervals.

Everything is evaluated by CasADi Functions from modeling/ mapped over all samples of a chunk at once (one
call per chunk, not one per sample). The flywheel energy is the controller's own output (after its guard).
"""
from __future__ import annotations

from functools import cached_property
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from pvfc.modeling.controller import Controller, unpack_parameters
from pvfc.modeling.fields import field_params, path_distance, plane_basis
from pvfc.modeling.plant import Plant
from pvfc.modeling.robot import robot_model
from pvfc.modeling.spec import RobotSpec
from pvfc.modeling.variables import parameter_size, parameter_slices

from .orientation import Orientation, orientation_of

if TYPE_CHECKING:
    from .master import Trace

# The C master records these per sample from the compiled signal function, in this order ("space": the task
# point's position, 2 entries on a planar robot, 3 on a spatial one).
SIGNAL_LAYOUT = (("x", "space"), ("E_robot", 1), ("E_wall", 1), ("V", "nq"), ("path_distance", 1))


def signal_width(spec: RobotSpec, size: int | str) -> int:
    """Entries of a SIGNAL_LAYOUT signal for this robot."""
    return spec.nq if size == "nq" else spec.space if size == "space" else int(size)


class Analyzer:
    """Derived signals of a run. `plant_spec` is the plant's robot when it differs from the controller's
    (model mismatch): energies are the plant's true ones, the path and field are the controller's."""

    def __init__(self, spec: RobotSpec, controller: Controller | None = None, plant_spec: RobotSpec | None = None):
        self.spec = spec
        self.controller = controller or Controller(spec)
        self.plant_spec = plant_spec or spec
        self.slices = parameter_slices(spec)

    @cached_property
    def signal_function(self) -> ca.Function:
        """(q, dq, p, wall) -> (x[space], E_robot, E_wall, V[m], d): one sample's derived signals."""
        spec, model = self.spec, self.controller.model
        p = ca.SX.sym("p", parameter_size(spec))
        plant_model = model if self.plant_spec == spec else robot_model(self.plant_spec)
        plant = Plant(plant_model)
        par = unpack_parameters(spec, p)
        # the plant's energies at the controller's symbols (same joints, maybe other masses)
        energy = plant.energy(model.q, model.dq, plant.wall)
        V = self.controller.field_function(model.q, p)[0]
        d = path_distance(spec, model.x, par)
        # the task point: x, y, and z on a spatial robot
        return ca.Function(f"{spec.name}_bench_signals", [model.q, model.dq, p, plant.wall],
                           [model.x, energy[0], energy[1], V, d], ["q", "dq", "p", "wall"],
                           ["x", "E_robot", "E_wall", "V", "path_distance"])

    def signals(self, trace: "Trace") -> dict[str, np.ndarray]:
        """All per-sample signals of a trace (arrays with one row per sample)."""
        return self.chunk_signals(trace.t, trace.q, trace.dq, trace.outputs, trace.p, trace.wall)

    def chunk_signals(self, t: np.ndarray, q: np.ndarray, dq: np.ndarray, outputs: dict[str, np.ndarray],
                      p: np.ndarray, wall: np.ndarray) -> dict[str, np.ndarray]:
        """Signals of consecutive samples (a whole run, or one chunk of a long one)."""
        f = self.signal_function.map(t.size)
        x, E_robot, E_wall, V, d = (np.array(v) for v in f(q.T, dq.T, p, wall))
        return self.assemble(t, q, dq, outputs, x.T, E_robot.ravel(), E_wall.ravel(), V.T, d.ravel())

    @staticmethod
    def assemble(t, q, dq, outputs, x, E_robot, E_wall, V, d) -> dict[str, np.ndarray]:
        """The signal dict from the per-sample values of the signal function (x: rows of (x, y) or (x, y, z))."""
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # a diverged run: inf and NaN
            norm = np.linalg.norm(dq, axis=1) * np.linalg.norm(V, axis=1)
            cos = np.where(norm > 1e-12, np.sum(dq * V, axis=1) / np.where(norm > 0, norm, 1.0), np.nan)
        E_fly = outputs["E_flywheel"]
        sig = {
            "t": t, "q": q, "dq": dq, "x": x[:, 0], "y": x[:, 1],
            "E_robot": E_robot, "E_flywheel": E_fly, "E_wall": E_wall,
            "E_stored": E_robot + E_fly + E_wall,
            "V": V, "path_distance": d.ravel(), "alignment": cos,
        }
        if x.shape[1] == 3:
            sig["z"] = x[:, 2]
        for key, value in outputs.items():
            sig.setdefault(key, value)
        return sig

    def limits(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(p)[self.slices["T_min"]], np.asarray(p)[self.slices["T_max"]]

    def value(self, p: np.ndarray, name: str) -> float:
        return float(np.asarray(p)[self.slices[name]][0])

    def values(self, p: np.ndarray) -> dict[str, float]:
        """Every scalar parameter's value by name (per-cable ones: their first entry)."""
        return {name: self.value(p, name) for name in self.slices}

    def orientation(self, p: np.ndarray) -> Orientation | None:
        """The orientation coordinates and target of a platform at the parameters p (None: no orientation)."""
        return orientation_of(self.spec.kind, self.values(p))

    def revolution_center(self, p: np.ndarray) -> tuple[float, float]:
        """The centre the laps are counted around, in the coordinates of `revolution_xy`."""
        return (0.0, 0.0) if self.spec.space == 3 else (self.value(p, "center_x"), self.value(p, "center_y"))

    def revolution_xy(self, p: np.ndarray, q: np.ndarray, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, ...]:
        """Where the laps round the path are counted: the task point's x, y for a planar path; for a circle in
        space, the reference point's coordinates in the circle's own plane (a vertical circle projects onto a
        line in x, y, where no lap can be seen)."""
        if self.spec.space != 3:
            return x, y
        values = {fp.name: self.value(p, fp.name) for fp in field_params(self.spec)}
        centre, e1, e2 = plane_basis(values)
        e = np.asarray(q, dtype=float)[:, :3] - centre
        return e @ e1, e @ e2
