"""A minimal side-by-side (Jacobi) co-simulation master for a pvfc controller FMU and its plant FMU, with fmpy.

At each communication point t_k it does what a master that steps its FMUs side by side does: read every
output (the plant's q, dq at t_k; the controller's T, still computed from the inputs it was given at
t_{k-1}), then set every input (the controller's q, dq at t_k; the plant's T), then doStep both over
[t_k, t_k + h]. The plant therefore holds over [t_k, t_k + h] the tension computed from the pose at t_{k-1}.

tests/test_side_by_side.py compares it with the bench's side-by-side ordering; run as a script it prints
E_aug over a run (docs/fmu.md's figures):

    python tests/jacobi_master.py CONTROLLER.fmu PLANT.fmu --seconds 120 --refill 0.005
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


@dataclass
class JacobiRun:
    """One row per communication point t_k = k h, k = 0..n_steps."""
    t: np.ndarray
    q: np.ndarray          # the plant's state at t_k
    dq: np.ndarray
    T_applied: np.ndarray  # what the plant held over [t_k, t_k + h]: read before the inputs at t_k were set
    T: np.ndarray          # the controller's tensions for the inputs at t_k (what its doStep holds and books)
    E_aug: np.ndarray      # the controller's E_aug for the inputs at t_k
    E_flywheel: np.ndarray
    status: np.ndarray


class _Fmu:
    """One FMI 2 Co-Simulation instance, variables by name."""

    def __init__(self, path: Path, name: str):
        md = read_model_description(str(path))
        if md.coSimulation is None or not str(md.fmiVersion).startswith("2"):
            raise ValueError(f"{path}: not an FMI 2.0 Co-Simulation FMU")
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)

    def refs(self, names: list[str]) -> list[int]:
        missing = [n for n in names if n not in self.vr]
        if missing:
            raise KeyError(f"no variable(s) {', '.join(missing)} in the FMU")
        return [self.vr[n] for n in names]

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


def _names(fmu: _Fmu, prefix: str) -> list[str]:
    """prefix1, prefix2, ... as long as the FMU has them."""
    out: list[str] = []
    while f"{prefix}{len(out) + 1}" in fmu.vr:
        out.append(f"{prefix}{len(out) + 1}")
    return out


def run_jacobi(controller: Path, plant: Path, h: float, n_steps: int,
               parameters: dict[str, float] | None = None, plant_first: bool = False) -> JacobiRun:
    """n_steps communication steps of h from the plant's start, controller parameters set by name.
    plant_first: order the loop instead (Gauss-Seidel, plant first: the plant's output reaches the controller
    within the communication point, as pvfc's own master does), for comparison."""
    ctl, pl = _Fmu(controller, "controller"), _Fmu(plant, "plant")
    try:
        x_names = _names(pl, "q") + _names(pl, "dq")
        t_names = _names(ctl, "T")
        vx_p, vx_c = pl.refs(x_names), ctl.refs(x_names)
        vt_c, vt_p = ctl.refs(t_names), pl.refs(t_names)
        v_energy, v_status = ctl.refs(["E_aug", "E_flywheel"]), ctl.refs(["status"])
        for name, value in (parameters or {}).items():
            ctl.fmu.setReal(ctl.refs([name]), [float(value)])
        for f in (ctl, pl):
            f.fmu.enterInitializationMode()
        ctl.fmu.setReal(vx_c, pl.fmu.getReal(vx_p))  # the controller starts from the plant's start
        for f in (ctl, pl):
            f.fmu.exitInitializationMode()
        rows = n_steps + 1
        x, t_app, t_cmd = np.zeros((rows, len(x_names))), np.zeros((rows, len(t_names))), np.zeros((rows, len(t_names)))
        energy, status = np.zeros((rows, 2)), np.zeros(rows, dtype=np.int64)
        for k in range(rows):
            x[k] = pl.fmu.getReal(vx_p)            # every output first ...
            if plant_first:
                ctl.fmu.setReal(vx_c, list(x[k]))
            t_app[k] = ctl.fmu.getReal(vt_c)       # ... the controller's still from the inputs at t_{k-1}
            ctl.fmu.setReal(vx_c, list(x[k]))      # then every input
            pl.fmu.setReal(vt_p, list(t_app[k]))
            # reading after the inputs advances nothing (outputs are evaluated on a copy): what doStep books
            t_cmd[k] = ctl.fmu.getReal(vt_c)
            energy[k] = ctl.fmu.getReal(v_energy)
            status[k] = ctl.fmu.getInteger(v_status)[0]
            if k == n_steps:
                break
            t = k * h
            pl.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            ctl.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    finally:
        ctl.close()
        pl.close()
    m = x.shape[1] // 2
    return JacobiRun(t=np.arange(rows) * h, q=x[:, :m], dq=x[:, m:], T_applied=t_app, T=t_cmd,
                     E_aug=energy[:, 0], E_flywheel=energy[:, 1], status=status)


def main() -> None:
    ap = argparse.ArgumentParser(description="E_aug of a pvfc controller FMU and its plant FMU stepped side by side")
    ap.add_argument("controller", type=Path)
    ap.add_argument("plant", type=Path)
    ap.add_argument("--h", type=float, default=1e-3, help="communication step [s]")
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--refill", type=float, default=0.0, help="the controller's energy_refill [W]")
    ap.add_argument("--plant-first", action="store_true", help="Gauss-Seidel, plant first, instead")
    a = ap.parse_args()
    n = int(round(a.seconds / a.h))
    run = run_jacobi(a.controller, a.plant, a.h, n, {"energy_refill": a.refill}, a.plant_first)
    for s in sorted({0.0, 20.0, 60.0, 120.0, a.seconds}):
        k = int(round(s / a.h))
        if k <= n:
            print(f"t = {s:6.1f} s  E_aug = {run.E_aug[k]:.6f} J")
    print(f"T in [{run.T.min():.3f}, {run.T.max():.3f}] N, statuses {sorted(set(run.status.tolist()))}")


if __name__ == "__main__":
    main()
