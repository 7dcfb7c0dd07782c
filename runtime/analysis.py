"""Post-processing of a closed-loop trace: end-effector path, energies, field alignment, gamma intervals.

Everything is evaluated by CasADi Functions from modeling/ mapped over all samples at once (one call per
signal, not one per sample). For a backend that does not expose the flywheel or the paper / ball
intervals (the FMU), they are replayed with the controller's CasADi step Function on the recorded
inputs: the flywheel update depends only on q, dq and the parameters, so the replay is the same law.
"""
from __future__ import annotations

from functools import cached_property

import casadi as ca
import numpy as np

from pvfc.modeling.controller import Controller, unpack_parameters
from pvfc.modeling.fields import field_class
from pvfc.modeling.plant import Plant
from pvfc.modeling.spec import RobotSpec
from pvfc.modeling.variables import parameter_size, parameter_slices

from .master import Trace


class Analyzer:
    def __init__(self, spec: RobotSpec, controller: Controller | None = None):
        self.spec = spec
        self.controller = controller or Controller(spec)
        self.slices = parameter_slices(spec)

    @cached_property
    def signal_function(self) -> ca.Function:
        """(q, dq, qf, p, wall) -> (x[2], E_robot, E_flywheel, E_wall, V[m], d): one sample's derived signals."""
        spec, model = self.spec, self.controller.model
        qf = ca.SX.sym("qf", spec.nf)
        p = ca.SX.sym("p", parameter_size(spec))
        plant = Plant(model)
        par = unpack_parameters(spec, p)
        E_robot, E_wall = plant.energy(model.q, model.dq, plant.wall)
        V = self.controller.field_function(model.q, p)[0]
        d, _ = field_class(spec.field.kind).geometry(model.x, par)
        E_fly = 0.5 * par["m_f"] * ca.dot(qf, qf)
        return ca.Function("signals", [model.q, model.dq, qf, p, plant.wall],
                           [model.x, E_robot, E_fly, E_wall, V, d])

    def replay_flywheel(self, q: np.ndarray, dq: np.ndarray, p: np.ndarray, h: float) -> dict[str, np.ndarray]:
        """qf, gamma_paper, gamma_ball, E_field at every sample, by the CasADi step on the recorded q, dq."""
        spec = self.spec
        step, init = self.controller.step, self.controller.init
        n = q.shape[0]
        qf_s, q_s, dq_s = ca.SX.sym("qf", spec.nf), ca.SX.sym("q", spec.nq), ca.SX.sym("dq", spec.nq)
        p_s = ca.SX.sym("p", parameter_size(spec))
        # T_hold only feeds the safe tension of bad samples; neither qf nor the intervals depend on it.
        out = step(q_s, dq_s, qf_s, ca.DM.zeros(spec.nt), h, p_s)
        f = ca.Function("replay", [qf_s, q_s, dq_s, p_s], [out[7], out[8], out[9], out[10]])
        acc = f.mapaccum("replay_acc", n)
        qf0 = np.array(init(q[0], dq[0], p)[0]).ravel()
        res = acc(qf0, q.T, dq.T, np.tile(np.asarray(p)[:, None], (1, n)))
        qf_next = np.array(res[0]).T
        return {"qf": np.vstack([qf0[None, :], qf_next[:-1]]),
                "gamma_paper": np.array(res[1]).T, "gamma_ball": np.array(res[2]).T,
                "E_field": np.array(res[3]).ravel()}

    def signals(self, trace: Trace) -> dict[str, np.ndarray]:
        """All per-sample signals of a trace (arrays with one row per sample)."""
        out = dict(trace.outputs)
        if any(key not in out for key in ("qf", "gamma_paper", "gamma_ball", "E_field")):
            for key, value in self.replay_flywheel(trace.q, trace.dq, trace.p, trace.h).items():
                out.setdefault(key, value)
        n = trace.t.size
        f = self.signal_function.map(n)
        x, E_robot, E_fly, E_wall, V, d = (np.array(v) for v in f(trace.q.T, trace.dq.T, out["qf"].T,
                                                                      trace.p, trace.wall))
        dq = trace.dq
        V = V.T
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # a diverged run: inf and NaN
            norm = np.linalg.norm(dq, axis=1) * np.linalg.norm(V, axis=1)
            cos = np.where(norm > 1e-12, np.sum(dq * V, axis=1) / np.where(norm > 0, norm, 1.0), np.nan)
        sig = {
            "t": trace.t, "q": trace.q, "dq": dq, "x": x[0], "y": x[1],
            "E_robot": E_robot.ravel(), "E_flywheel": E_fly.ravel(), "E_wall": E_wall.ravel(),
            "E_stored": E_robot.ravel() + E_fly.ravel() + E_wall.ravel(),
            "V": V, "path_distance": d.ravel(), "alignment": cos,
        }
        for key in ("T", "tau", "gamma", "gamma_min", "gamma_max", "gamma_paper", "gamma_ball", "E_aug",
                    "status", "qf", "E_field"):
            sig[key] = out[key]
        return sig

    def limits(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(p)[self.slices["T_min"]], np.asarray(p)[self.slices["T_max"]]

    def value(self, p: np.ndarray, name: str) -> float:
        return float(np.asarray(p)[self.slices[name]][0])
