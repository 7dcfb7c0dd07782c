"""Compile generated C and load it through ctypes (tests, `pvfc generate`'s check, the bench)."""
from __future__ import annotations

import ctypes
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pvfc.modeling import controller as _controller  # noqa: F401 (registers the state's law-derived sizes)
from pvfc.modeling import interface as itf
from pvfc.modeling.spec import RobotSpec
from pvfc.modeling.variables import parameter_slices, parameter_variables

STRICT_FLAGS = ("-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror")


class BuildError(RuntimeError):
    pass


@dataclass(frozen=True)
class BuildOptions:
    cc: str = "cc"
    opt: str = "-O2"
    use_float: bool = False
    extra: tuple[str, ...] = ()


def find_compiler(cc: str) -> str:
    path = shutil.which(cc)
    if path is None:
        raise BuildError(f"C compiler {cc!r} not found on PATH (install gcc, or set --cc)")
    return path


def compile_shared(sources: list[str], out: Path, cwd: Path, what: str, options: BuildOptions = BuildOptions(),
                   flags: tuple[str, ...] = ()) -> Path:
    """Compile `sources` (relative to cwd, or absolute) into the shared library `out` with the strict
    warning set; any diagnostic at all is an error, reported with the command and the compiler's text."""
    cc = find_compiler(options.cc)
    out = Path(out).resolve()  # the compiler runs in cwd
    cmd = [cc, *STRICT_FLAGS, options.opt, "-fPIC", "-shared", *flags, *options.extra, *sources,
           "-o", str(out), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd)
    if proc.returncode != 0:
        raise BuildError(f"compiling {what} failed ({' '.join(cmd)}):\n{proc.stderr}")
    if proc.stderr.strip():
        raise BuildError(f"compiler printed diagnostics for {what}:\n{proc.stderr}")
    return out


def build_shared(spec: RobotSpec, src_dir: Path, out: Path, options: BuildOptions = BuildOptions()) -> Path:
    """Build generated/<robot>/*.c into a shared library with the strict warning set."""
    src_dir = Path(src_dir).resolve()
    sources = sorted(str(p) for p in src_dir.glob(f"{spec.name}_*.c"))
    if not sources:
        raise BuildError(f"no generated C sources for {spec.name!r} in {src_dir}")
    defines = (f"-D{spec.name.upper()}_USE_FLOAT",) if options.use_float else ()
    return compile_shared(sources, out, src_dir, spec.name, options, (*defines, f"-I{src_dir}"))


class CController:
    """ctypes view of <robot>_pvfc_init / _step_all (every output) / _step (the hot path, the diagnostic
    intervals left empty); struct layouts come from the variable list."""

    def __init__(self, spec: RobotSpec, library: Path, use_float: bool = False):
        self.spec = spec
        self.lib = ctypes.CDLL(str(library))
        real = ctypes.c_float if use_float else ctypes.c_double
        self.real = real
        self.dtype = np.float32 if use_float else np.float64
        fields = []
        for v in parameter_variables(spec):
            base = ctypes.c_int if v.integer else real
            fields.append((v.name, base * v.size if v.size > 1 else base))
        self.Params = type("Params", (ctypes.Structure,), {"_fields_": fields})

        def ctype(port: itf.Port):
            base = ctypes.c_uint if port.flags else real
            return base if port.scalar else base * port.dim(spec)

        self.State = type("State", (ctypes.Structure,), {"_fields_": [(p.name, ctype(p)) for p in itf.STATE]})
        self.Output = type("Output", (ctypes.Structure,),
                           {"_fields_": [(p.name, ctype(p)) for p in itf.output_ports()]})
        name = spec.name
        self._default = getattr(self.lib, f"{name}_params_default")
        self._default.argtypes = [ctypes.POINTER(self.Params)]
        self._default.restype = None
        self._init = getattr(self.lib, f"{name}_pvfc_init")
        self._init.argtypes = [ctypes.POINTER(self.State), ctypes.POINTER(self.Params),
                               ctypes.POINTER(real), ctypes.POINTER(real)]
        self._init.restype = ctypes.c_uint
        self._step = getattr(self.lib, f"{name}_pvfc_step_all")
        self._step_lean = getattr(self.lib, f"{name}_pvfc_step")
        for fn in (self._step, self._step_lean):
            fn.argtypes = [ctypes.POINTER(self.State), ctypes.POINTER(self.Params),
                           ctypes.POINTER(real), ctypes.POINTER(real), real, ctypes.POINTER(self.Output)]
            fn.restype = ctypes.c_uint
        self.params = self.default_params()
        self.state = self.State()
        self.output = self.Output()

    def default_params(self):
        p = self.Params()
        self._default(ctypes.byref(p))
        return p

    def set_parameter_vector(self, p_vec) -> None:
        """Fill self.params from a packed CasADi parameter vector."""
        slices = parameter_slices(self.spec)
        for v in parameter_variables(self.spec):
            chunk = p_vec[slices[v.name]]
            if v.size > 1:
                getattr(self.params, v.name)[:] = [float(x) for x in chunk]
            else:
                setattr(self.params, v.name, int(round(chunk[0])) if v.integer else float(chunk[0]))

    def _vec(self, x):
        arr = np.ascontiguousarray(x, dtype=self.dtype)
        return arr, arr.ctypes.data_as(ctypes.POINTER(self.real))

    def init(self, q, dq) -> int:
        (_qa, qp), (_da, dp) = self._vec(q), self._vec(dq)  # the arrays stay alive through the call
        return int(self._init(ctypes.byref(self.state), ctypes.byref(self.params), qp, dp))

    def step(self, q, dq, h: float, diagnostics: bool = True) -> int:
        """One sample; diagnostics=False calls the hot path only (gamma_min, gamma_max, gamma_paper, gamma_ball left
        empty)."""
        (_qa, qp), (_da, dp) = self._vec(q), self._vec(dq)  # the arrays stay alive through the call
        fn = self._step if diagnostics else self._step_lean
        return int(fn(ctypes.byref(self.state), ctypes.byref(self.params), qp, dp, h, ctypes.byref(self.output)))

    @property
    def qf(self) -> np.ndarray:
        return np.array(self.state.qf[:], dtype=float)

    @property
    def T(self) -> np.ndarray:
        return np.array(self.output.T[:], dtype=float)
