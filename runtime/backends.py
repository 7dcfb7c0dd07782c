"""Controller backends for the co-simulation master: the generated C (ctypes) and the controller FMU (fmpy).

A backend sees the master's state buffer x = [q; dq] (fixed for a run) and follows the master-loop order of docs/fmu.md:
`sample(k, t)` sets the inputs q, dq at t and makes the tensions for [t, t+h] available at `T_address`
(n doubles, read by the plant), recording the outputs as row k; `advance(t, h)` then steps the controller
over [t, t+h]. The loop is the hot path (10^4 samples per scenario), so the per-sample work is
preallocated ctypes calls and memmoves, no Python-level array building.
"""
from __future__ import annotations

import ctypes
import re
from abc import ABC, abstractmethod
from pathlib import Path

import numpy as np

from pvfc.codegen.cbuild import CController
from pvfc.modeling import interface as itf
from pvfc.modeling.interface import output_variables
from pvfc.modeling.spec import RobotSpec
from pvfc.modeling.variables import (
    STATUS_EBAR_TOO_SMALL,
    STATUS_INVALID_INPUT,
    parameter_slices,
    parameter_variables,
)

from .fmi import FmuInstance


def record_keys() -> tuple[str, ...]:
    """Keys every backend's take() returns: the output ports of modeling.interface."""
    return tuple(p.name for p in itf.output_ports())


RECORD_KEYS = record_keys()


class BackendError(RuntimeError):
    pass


def _address(a: np.ndarray) -> int:
    return a.ctypes.data


class ControllerBackend(ABC):
    """One controller instance driven sample by sample by the master."""

    name: str = "?"

    @abstractmethod
    def start(self, x: np.ndarray, p: np.ndarray, h: float, rows: int) -> int:
        """Set the parameters p, initialise at x = [q; dq]; allocate `rows` record rows; return init status."""

    @property
    @abstractmethod
    def T_address(self) -> int:
        """Address of the n tensions produced by the last `sample` (stable for the whole run)."""

    @abstractmethod
    def sample(self, row: int) -> None:
        """Inputs q, dq from x at t_k, outputs for [t_k, t_k + h], recorded as record row `row`."""

    @abstractmethod
    def advance(self, t: float, h: float) -> None:
        """Step the controller over [t, t+h] with the inputs of the last sample held."""

    @abstractmethod
    def take(self, n: int) -> dict[str, np.ndarray]:
        """The first n record rows, decoded: arrays with one row per sample, keyed by RECORD_KEYS."""

    @abstractmethod
    def c_binding(self) -> dict:
        """What runtime.cloop's C master needs to drive this controller (function pointers, buffers)."""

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
        # one record row per sample is a byte copy of the C output struct; numpy reads its layout from ctypes
        self._out_dtype = np.dtype(self.ctl.Output)
        if self._out_dtype.itemsize != ctypes.sizeof(self.ctl.Output):
            raise BackendError(f"output struct layout mismatch: numpy {self._out_dtype.itemsize} bytes, "
                               f"ctypes {ctypes.sizeof(self.ctl.Output)} bytes")

    def start(self, x, p, h, rows):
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
        self._out_rec = np.zeros(rows, dtype=self._out_dtype)
        self._out_addr = ctypes.addressof(c.output)
        self._out_size = self._out_dtype.itemsize
        return int(c._init(ctypes.byref(c.state), ctypes.byref(c.params), self._q_ptr, self._dq_ptr))

    @property
    def T_address(self):
        return ctypes.addressof(self.ctl.output)  # T is the first member of the output struct

    def sample(self, row):
        self.ctl._step(*self._args)
        ctypes.memmove(_address(self._out_rec) + row * self._out_size, self._out_addr, self._out_size)

    def advance(self, t, h):
        if h != self._h:
            raise BackendError(f"the C backend was started with h = {self._h}, asked to advance by {h}")

    def take(self, n):
        rec = self._out_rec[:n]
        out = {name: np.array(rec[name], dtype=float) for name in rec.dtype.names}
        out["status"] = rec["status"].astype(np.int64)
        return out

    def c_binding(self):
        c = self.ctl
        return {"kind": 0, "step": ctypes.cast(c._step, ctypes.c_void_p).value, "st": ctypes.addressof(c.state),
                "par": ctypes.addressof(c.params), "out": ctypes.addressof(c.output), "out_size": self._out_size,
                "rec_out": _address(self._out_rec), "rec_status": 0}


class FMUBackend(ControllerBackend):
    """The controller FMU (FMI 2.0 or 3.0 Co-Simulation) through its raw FMI calls (runtime.fmi)."""

    name = "fmu"

    def __init__(self, spec: RobotSpec, fmu_path: Path):
        self.spec = spec
        m = spec.nq
        self._inputs = [f"q{i + 1}" for i in range(m)] + [f"dq{i + 1}" for i in range(m)]
        self._real_names = [v.name for v in output_variables(spec) if not v.integer]
        self.fmi = FmuInstance(fmu_path, spec.name, self._inputs + self._real_names + ["status"], self._check_robot)
        self._vr_in = self.fmi.refs(self._inputs)
        self._vr_out = self.fmi.refs(self._real_names)
        self._vr_status = self.fmi.refs(["status"])
        self._out = np.zeros(len(self._real_names))
        self._status = np.zeros(1, dtype=np.int32)

    def _check_robot(self, fmi: FmuInstance) -> None:
        """The FMU must be this spec's controller: the names it needs exist in a superset too (an arm3c8
        FMU has q1, q2, T1..T6), so compare the model and the counts of joint inputs and tension outputs."""
        spec = self.spec
        expected = f"{spec.name}_pvfc"  # pvfc.fmu's controller modelIdentifier
        if fmi.model_identifier != expected:
            raise BackendError(f"{fmi.path}: FMU model {fmi.model_identifier!r} ({fmi.model_name}) is not the "
                               f"controller of robot {spec.name!r} (modelIdentifier {expected!r})")

        def count(pattern: str, causality: str) -> int:
            return sum(1 for name, c in fmi.causality.items() if c == causality and re.fullmatch(pattern, name))

        counts = {"q inputs": (count(r"q\d+", "input"), spec.nq), "dq inputs": (count(r"dq\d+", "input"), spec.nq),
                  "T outputs": (count(r"T\d+", "output"), spec.nt)}
        wrong = [f"{k} {got} (expected {want})" for k, (got, want) in counts.items() if got != want]
        if wrong:
            raise BackendError(f"{fmi.path}: FMU does not match robot {spec.name!r} ({spec.nq} joints, "
                               f"{spec.nt} cables): {', '.join(wrong)}")

    def _set_parameters(self, p: np.ndarray) -> None:
        """Every parameter by name; per-cable limits through the FMU's T_min1..n / T_max1..n (the scalar
        T_min / T_max sets every cable)."""
        vr = self.fmi.vr
        slices = parameter_slices(self.spec)
        for v in parameter_variables(self.spec):
            chunk = [float(x) for x in p[slices[v.name]]]
            if v.size == 1:
                self.fmi.set_value(v.name, chunk[0])
            elif all(f"{v.name}{j + 1}" in vr for j in range(v.size)):
                for j, value in enumerate(chunk):
                    self.fmi.set_value(f"{v.name}{j + 1}", value)
            elif len(set(chunk)) == 1:
                self.fmi.set_value(v.name, chunk[0])
            else:
                raise BackendError(f"{self.fmi.path.name}: parameter {v.name} is one scalar in this FMU; "
                                   f"per-cable values {chunk} cannot be set (use --backend c)")

    def start(self, x, p, h, rows):
        fmi = self.fmi
        self._set_parameters(np.asarray(p, dtype=float))
        self._x = x
        self._n_in, self._n_out = len(self._inputs), len(self._real_names)
        self._x_ptr = ctypes.cast(_address(x), ctypes.POINTER(ctypes.c_double))
        self._out_ptr = ctypes.cast(_address(self._out), ctypes.POINTER(ctypes.c_double))
        self._status_ptr = ctypes.cast(_address(self._status), ctypes.POINTER(ctypes.c_int))
        fmi.enter_initialization(0.0)
        fmi.check("setting the start inputs", fmi.set_real(fmi.component, self._vr_in, self._n_in, self._x_ptr))
        fmi.exit_initialization()
        self._rec = np.zeros((rows, self._n_out))
        self._srec = np.zeros(rows, dtype=np.int32)
        self._row = 8 * self._n_out
        fmi.get_integer(fmi.component, self._vr_status, 1, self._status_ptr)
        # the FMU reports its first sample's status; keep the bits an init can set, as the C init returns
        return int(self._status[0]) & (STATUS_INVALID_INPUT | STATUS_EBAR_TOO_SMALL)

    @property
    def T_address(self):
        return _address(self._out)  # T1..Tn come first in the output list

    def sample(self, row):
        fmi = self.fmi
        c = fmi.component
        s = fmi.set_real(c, self._vr_in, self._n_in, self._x_ptr)
        s |= fmi.get_real(c, self._vr_out, self._n_out, self._out_ptr)
        s |= fmi.get_integer(c, self._vr_status, 1, self._status_ptr)
        if s > 1:
            fmi.check("setting inputs / reading outputs", s)
        ctypes.memmove(_address(self._rec) + row * self._row, self._out_ptr, self._row)
        self._srec[row] = self._status[0]

    def advance(self, t, h):
        s = self.fmi.do_step(self.fmi.component, t, h)
        if s > 1:
            self.fmi.check(f"doStep at t = {t:g}", s)

    def take(self, n_rows):
        n, m = self.spec.nt, self.spec.nq
        rec = self._rec[:n_rows]
        col = {name: j for j, name in enumerate(self._real_names)}
        out = {"T": rec[:, :n].copy(), "tau": rec[:, n:n + m].copy()}
        for port in itf.output_ports():
            if port.name in ("T", "tau") or port.flags:
                continue
            width = port.dim(self.spec)
            if port.size == "2":  # an interval: two FMU scalars <name>_lo, <name>_hi
                out[port.name] = rec[:, [col[f"{port.name}_lo"], col[f"{port.name}_hi"]]].copy()
            elif width > 1:  # an array: <name>1 .. <name>n
                out[port.name] = rec[:, [col[f"{port.name}{i + 1}"] for i in range(width)]].copy()
            else:
                out[port.name] = rec[:, col[port.name]].copy()
        out["status"] = self._srec[:n_rows].astype(np.int64)
        return out

    def c_binding(self):
        fmi = self.fmi
        component = fmi.component.value if hasattr(fmi.component, "value") else fmi.component
        return {"kind": fmi.version - 1,  # the C master's PM_KIND_FMI2 (1) or PM_KIND_FMI3 (2)
                "component": component, **fmi.function_addresses(), "vr_in": ctypes.addressof(self._vr_in),
                "vr_out": ctypes.addressof(self._vr_out), "n_out": self._n_out,
                "vr_status": ctypes.addressof(self._vr_status), "fmi_out": _address(self._out),
                "rec_out": _address(self._rec), "rec_status": _address(self._srec)}

    def close(self):
        self.fmi.close()
