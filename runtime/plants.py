"""Plant steppers for the master: the modeling/ RK4 step, compiled to C (default) or as a CasADi Function.

Both integrate M q'' + C q' = A T + J^T f_wall over one control period with the tensions held (ZOH),
in place on the master's state buffer x = [q; dq], reading T from the controller backend's buffer.
"""
from __future__ import annotations

import ctypes
from abc import ABC, abstractmethod
from pathlib import Path

import numpy as np

from pvfc.modeling import interface as itf
from pvfc.modeling.plant import Plant
from pvfc.modeling.robot import RobotModel, robot_model
from pvfc.modeling.spec import RobotSpec

from .build import plant_function_name
from .fmi import FmuInstance


class PlantStepper(ABC):
    name: str = "?"

    @abstractmethod
    def start(self, x: np.ndarray, T_address: int, h: float, wall: np.ndarray) -> None:
        """Bind the state buffer x = [q; dq], the tension buffer (n doubles), the period and the wall."""

    @abstractmethod
    def step(self) -> None:
        """x <- state after h with the tensions held."""

    def close(self) -> None:
        pass


class CompiledPlant(PlantStepper):
    """`<robot>_plant_rk4` from build.plant_library, called with CasADi's C calling convention."""

    name = "c"

    def __init__(self, spec: RobotSpec, library: Path):
        self.spec = spec
        self.lib = ctypes.CDLL(str(library))
        fname = plant_function_name(spec)
        self._fn = getattr(self.lib, fname)
        self._fn.restype = ctypes.c_int
        self._fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int]
        work = getattr(self.lib, f"{fname}_work")
        sizes = [ctypes.c_int() for _ in range(4)]
        work.argtypes = [ctypes.POINTER(ctypes.c_int)] * 4
        work(*[ctypes.byref(s) for s in sizes])
        sz_arg, sz_res, sz_iw, sz_w = (max(s.value, 1) for s in sizes)
        self._arg = (ctypes.c_void_p * max(sz_arg, 5))()
        self._res = (ctypes.c_void_p * max(sz_res, 2))()
        self._iw = (ctypes.c_int * sz_iw)()
        self._w = (ctypes.c_double * sz_w)()

    def start(self, x, T_address, h, wall):
        m = self.spec.nq
        self._x = x
        self._next = np.zeros_like(x)
        self._h = np.array([h], dtype=float)
        self._wall = np.ascontiguousarray(wall, dtype=float)
        xa, na = x.ctypes.data, self._next.ctypes.data
        self._arg[0], self._arg[1], self._arg[2] = xa, xa + 8 * m, T_address
        self._arg[3], self._arg[4] = self._h.ctypes.data, self._wall.ctypes.data
        self._res[0], self._res[1] = na, na + 8 * m
        self._call = (self._arg, self._res, self._iw, self._w, 0)
        self._copy = (xa, na, 8 * 2 * m)

    def step(self):
        if self._fn(*self._call):
            raise RuntimeError(f"{plant_function_name(self.spec)} failed")
        ctypes.memmove(*self._copy)


class CasadiPlant(PlantStepper):
    """The same RK4 step evaluated by CasADi in process (slower; no compiler needed)."""

    name = "casadi"

    def __init__(self, spec: RobotSpec, substeps: int = 1, model: RobotModel | None = None):
        self.spec = spec
        self.fn = Plant(model or robot_model(spec)).rk4_step(substeps)

    def start(self, x, T_address, h, wall):
        self._x = x
        n = self.spec.nt
        self._T = np.ctypeslib.as_array((ctypes.c_double * n).from_address(T_address))
        self._h = float(h)
        self._wall = np.asarray(wall, dtype=float)

    def step(self):
        m = self.spec.nq
        x = self._x
        q, dq = self.fn(x[:m], x[m:], self._T, self._h, self._wall)
        x[:m] = np.asarray(q).ravel()
        x[m:] = np.asarray(dq).ravel()


class FMUPlant(PlantStepper):
    """The plant FMU of pvfc.fmu (inputs T, outputs q, dq; wall and start state as parameters)."""

    name = "fmu"

    def __init__(self, spec: RobotSpec, fmu_path: Path, substeps: int = 1):
        self.spec = spec
        # the tensions in, the joint state out: the plant's ports by name (modeling.interface)
        self._in = [f"{p.name}{i + 1}" for p in itf.PLANT_INPUTS for i in range(p.dim(spec))]
        self._out = [f"{p.name}{i + 1}" for p in itf.PLANT_OUTPUTS if p.name in ("q", "dq") for i in range(p.dim(spec))]
        # the wall vector's entries by FMU name; a planar robot's FMU has no wall_nz (its plant ignores it)
        self._wall_names = tuple(itf.fmu_name(p) for p in itf.WALL)
        self._wall_exposed = {itf.fmu_name(p) for p in itf.wall_ports(spec)}
        wall = [name for name in self._wall_names if name in self._wall_exposed]
        self.fmi = FmuInstance(fmu_path, f"{spec.name}_plant", self._in + self._out + wall)
        self.substeps = substeps

    def start(self, x, T_address, h, wall):
        fmi, m = self.fmi, self.spec.nq
        for name, value in zip(self._wall_names, wall, strict=True):
            if name in self._wall_exposed:
                fmi.set_value(name, value)
        for i in range(m):
            fmi.set_value(f"q0_{i + 1}", x[i])
            fmi.set_value(f"dq0_{i + 1}", x[m + i])
        fmi.set_value("substeps", self.substeps)
        fmi.enter_initialization(0.0)
        fmi.exit_initialization()
        self._x, self._h, self._k = x, float(h), 0
        self._vr_in, self._vr_out = fmi.refs(self._in), fmi.refs(self._out)
        dptr = ctypes.POINTER(ctypes.c_double)
        self._T_ptr = ctypes.cast(T_address, dptr)
        self._x_ptr = ctypes.cast(x.ctypes.data, dptr)
        self._n_in, self._n_out = len(self._in), len(self._out)

    def step(self):
        fmi = self.fmi
        c = fmi.component
        s = fmi.set_real(c, self._vr_in, self._n_in, self._T_ptr)
        s |= fmi.do_step(c, self._k * self._h, self._h)
        s |= fmi.get_real(c, self._vr_out, self._n_out, self._x_ptr)
        if s > 1:
            fmi.check(f"plant step {self._k}", s)
        self._k += 1

    def close(self):
        self.fmi.close()
