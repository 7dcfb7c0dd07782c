"""Controller backends for the co-simulation master: the generated C (ctypes) and the controller FMU (fmpy).

A backend sees the master's state buffer x = [q; dq] (fixed for a run) and follows DESIGN.md section 7:
`sample(k, t)` sets the inputs q, dq at t and makes the tensions for [t, t+h] available at `T_address`
(n doubles, read by the plant), recording the outputs as row k; `advance(t, h)` then steps the controller
over [t, t+h]. The loop is the hot path (10^4 samples per scenario), so the per-sample work is
preallocated ctypes calls and memmoves, no Python-level array building.
"""
from __future__ import annotations

import ctypes
from abc import ABC, abstractmethod
from pathlib import Path

import numpy as np

from pvfc.codegen.cbuild import CController
from pvfc.modeling.spec import RobotSpec
from pvfc.modeling.variables import output_variables, parameter_variables

# Keys every backend returns from finish(); optional: qf (k), gamma_paper (2), gamma_ball (2).
RECORD_KEYS = ("T", "tau", "gamma", "gamma_min", "gamma_max", "E_aug", "status")


class BackendError(RuntimeError):
    pass


def _address(a: np.ndarray) -> int:
    return a.ctypes.data


class ControllerBackend(ABC):
    """One controller instance driven sample by sample by the master."""

    name: str = "?"

    @abstractmethod
    def start(self, x: np.ndarray, p: np.ndarray, h: float, n_samples: int) -> int:
        """Set the parameters p, initialise at x = [q; dq]; allocate n_samples record rows; return init status."""

    @property
    @abstractmethod
    def T_address(self) -> int:
        """Address of the n tensions produced by the last `sample` (stable for the whole run)."""

    @abstractmethod
    def sample(self, k: int) -> None:
        """Inputs q, dq from x at t_k, outputs for [t_k, t_k + h], recorded as row k."""

    @abstractmethod
    def advance(self, t: float, h: float) -> None:
        """Step the controller over [t, t+h] with the inputs of the last sample held."""

    @abstractmethod
    def finish(self) -> dict[str, np.ndarray]:
        """Recorded outputs, arrays with one row per sample (RECORD_KEYS, plus what the backend has)."""

    def close(self) -> None:
        pass


class CBackend(ControllerBackend):
    """The generated C controller through ctypes: `<robot>_pvfc_step` computes T and advances the flywheel
    in one call. That equals FMI's set-inputs / read / doStep since the update uses only the inputs at t."""

    name = "c"

    def __init__(self, spec: RobotSpec, library: Path):
        self.spec = spec
        self.ctl = CController(spec, Path(library))
        if self.ctl.real is not ctypes.c_double:
            raise BackendError("the C backend records in double precision; build without USE_FLOAT")
        out_t = self.ctl.Output
        n, m, k = spec.nt, spec.nq, spec.nf
        self._out_dtype = np.dtype([("T", "f8", (n,)), ("tau", "f8", (m,)), ("gamma", "f8"), ("gamma_min", "f8"),
                                    ("gamma_max", "f8"), ("gamma_paper", "f8", (2,)), ("gamma_ball", "f8", (2,)),
                                    ("E_aug", "f8"), ("E_field", "f8"), ("status", "u4")], align=True)
        if self._out_dtype.itemsize != ctypes.sizeof(out_t):
            raise BackendError(f"output struct layout mismatch: numpy {self._out_dtype.itemsize} bytes, "
                               f"ctypes {ctypes.sizeof(out_t)} bytes")
        self._qf_bytes = 8 * k

    def start(self, x, p, h, n_samples):
        m = self.spec.nq
        c = self.ctl
        c.set_parameter_vector(p)
        self._x = x
        dptr = ctypes.POINTER(ctypes.c_double)
        self._q_ptr = ctypes.cast(_address(x), dptr)
        self._dq_ptr = ctypes.cast(_address(x) + 8 * m, dptr)
        self._h = float(h)
        self._args = (ctypes.byref(c.state), ctypes.byref(c.params), self._q_ptr, self._dq_ptr, self._h,
                      ctypes.byref(c.output))
        self._out_rec = np.zeros(n_samples, dtype=self._out_dtype)
        self._qf_rec = np.zeros((n_samples, self.spec.nf))
        self._out_addr = ctypes.addressof(c.output)
        self._out_size = self._out_dtype.itemsize
        self._state_addr = ctypes.addressof(c.state)  # qf is the first member of the state struct
        return int(c._init(ctypes.byref(c.state), ctypes.byref(c.params), self._q_ptr, self._dq_ptr))

    @property
    def T_address(self):
        return ctypes.addressof(self.ctl.output)  # T is the first member of the output struct

    def sample(self, k):
        ctypes.memmove(_address(self._qf_rec) + k * self._qf_bytes, self._state_addr, self._qf_bytes)
        self.ctl._step(*self._args)
        ctypes.memmove(_address(self._out_rec) + k * self._out_size, self._out_addr, self._out_size)

    def advance(self, t, h):
        if h != self._h:
            raise BackendError(f"the C backend was started with h = {self._h}, asked to advance by {h}")

    def finish(self):
        rec = self._out_rec
        out = {name: np.array(rec[name], dtype=float) for name in rec.dtype.names}
        out["status"] = rec["status"].astype(np.int64)
        out["qf"] = self._qf_rec.copy()
        return out


class FMUBackend(ControllerBackend):
    """The controller FMU (FMI 2.0 Co-Simulation) through fmpy's raw FMI calls."""

    name = "fmu"

    def __init__(self, spec: RobotSpec, fmu_path: Path, unpack_dir: Path | None = None):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.spec = spec
        self.path = Path(fmu_path)
        md = read_model_description(str(self.path))
        if md.coSimulation is None:
            raise BackendError(f"{self.path}: not a Co-Simulation FMU")
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self._types = {v.name: v.type for v in md.modelVariables}
        m = spec.nq
        inputs = [f"q{i + 1}" for i in range(m)] + [f"dq{i + 1}" for i in range(m)]
        reals = [v.name for v in output_variables(spec) if not v.integer]
        missing = [name for name in inputs + reals + ["status"] if name not in self.vr]
        if missing:
            raise BackendError(f"{self.path}: modelDescription.xml lacks variable(s) {', '.join(missing)}")
        self._unzip = extract(str(self.path), unzipdir=str(unpack_dir) if unpack_dir else None)
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=self._unzip,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=spec.name)
        self.fmu.instantiate()
        self._instantiated = True
        self._real_names = reals
        VR = ctypes.c_uint
        self._vr_in = (VR * len(inputs))(*[self.vr[n] for n in inputs])
        self._vr_out = (VR * len(reals))(*[self.vr[n] for n in reals])
        self._vr_status = (VR * 1)(self.vr["status"])
        self._out = np.zeros(len(reals))
        self._status = np.zeros(1, dtype=np.int32)
        f = self.fmu._functions
        self._set_real, self._get_real = f["fmi2SetReal"], f["fmi2GetReal"]
        self._get_int, self._do_step = f["fmi2GetInteger"], f["fmi2DoStep"]

    def _check(self, what: str, status: int) -> None:
        if status > 1:  # fmi2Warning
            raise BackendError(f"{self.path.name}: {what} returned FMI status {status}")

    def _set_parameters(self, p: np.ndarray) -> None:
        i = 0
        for v in parameter_variables(self.spec):
            chunk = [float(x) for x in p[i:i + v.size]]
            i += v.size
            names = [v.name] if v.size == 1 else [f"{v.name}{j + 1}" for j in range(v.size)]
            if v.size > 1 and names[0] not in self.vr and v.name in self.vr:
                if len(set(chunk)) != 1:
                    raise BackendError(f"{self.path.name}: parameter {v.name} is one scalar in the FMU; "
                                       f"per-cable values {chunk} cannot be set")
                names, chunk = [v.name], chunk[:1]
            for name, value in zip(names, chunk):
                if name not in self.vr:
                    raise BackendError(f"{self.path.name}: no parameter {name!r} in modelDescription.xml")
                if self._types[name] in ("Integer", "Enumeration"):
                    self.fmu.setInteger([self.vr[name]], [int(round(value))])
                elif self._types[name] == "Boolean":
                    self.fmu.setBoolean([self.vr[name]], [value > 0.5])
                else:
                    self.fmu.setReal([self.vr[name]], [value])

    def start(self, x, p, h, n_samples):
        fmu = self.fmu
        fmu.setupExperiment(startTime=0.0)
        self._set_parameters(np.asarray(p, dtype=float))
        self._x = x
        m = self.spec.nq
        fmu.enterInitializationMode()
        self._x_ptr = ctypes.cast(_address(x), ctypes.POINTER(ctypes.c_double))
        self._check("fmi2SetReal", self._set_real(fmu.component, self._vr_in, 2 * m, self._x_ptr))
        fmu.exitInitializationMode()
        self._out_ptr = ctypes.cast(_address(self._out), ctypes.POINTER(ctypes.c_double))
        self._status_ptr = ctypes.cast(_address(self._status), ctypes.POINTER(ctypes.c_int))
        self._rec = np.zeros((n_samples, len(self._real_names)))
        self._srec = np.zeros(n_samples, dtype=np.int32)
        self._row = 8 * len(self._real_names)
        self._n_in = 2 * m
        self._n_out = len(self._real_names)
        self._get_int(fmu.component, self._vr_status, 1, self._status_ptr)
        return int(self._status[0])

    @property
    def T_address(self):
        return _address(self._out)  # T1..Tn come first in the output list

    def sample(self, k):
        c = self.fmu.component
        s = self._set_real(c, self._vr_in, self._n_in, self._x_ptr)
        s |= self._get_real(c, self._vr_out, self._n_out, self._out_ptr)
        s |= self._get_int(c, self._vr_status, 1, self._status_ptr)
        if s > 1:
            self._check(f"setting inputs / reading outputs at sample {k}", s)
        ctypes.memmove(_address(self._rec) + k * self._row, self._out_ptr, self._row)
        self._srec[k] = self._status[0]

    def advance(self, t, h):
        s = self._do_step(self.fmu.component, t, h, 1)
        if s > 1:
            self._check(f"fmi2DoStep at t = {t:g}", s)

    def finish(self):
        n, m = self.spec.nt, self.spec.nq
        rec = self._rec
        out = {"T": rec[:, :n].copy(), "tau": rec[:, n:n + m].copy()}
        for j, name in enumerate(("gamma", "gamma_min", "gamma_max", "E_aug")):
            out[name] = rec[:, n + m + j].copy()
        out["status"] = self._srec.astype(np.int64)
        return out

    def close(self):
        import shutil

        if self._instantiated:
            try:
                self.fmu.terminate()
            finally:
                self.fmu.freeInstance()
                self._instantiated = False
        shutil.rmtree(self._unzip, ignore_errors=True)
