"""The C master loop (runtime/c/pvfc_master.c) as a chunk stepper: same order and numbers as master.PyLoop
with the compiled plant, without a Python iteration per sample."""
from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from pvfc.modeling.spec import RobotSpec

from .analysis import SIGNAL_LAYOUT, signal_width
from .backends import ControllerBackend
from .build import plant_function_name, signals_function_name
from .master import Chunk
from .sensing import MAX_NQ, MAX_NT, IoModel, PvfcIo

MAX_X = 2 * MAX_NQ  # PM_MAX_X of pvfc_master.c
_vp, _int, _dbl, _long, _size = ctypes.c_void_p, ctypes.c_int, ctypes.c_double, ctypes.c_long, ctypes.c_size_t


class PmLoop(ctypes.Structure):
    _fields_ = [
        ("nq", _int), ("nt", _int), ("h", _dbl),
        ("plant", _vp), ("plant_iw", _vp), ("plant_w", _vp), ("wall", _vp),
        ("signals", _vp), ("signals_iw", _vp), ("signals_w", _vp), ("p", _vp), ("n_sig", _int), ("n_pos", _int),
        ("kind", _int), ("step", _vp), ("st", _vp), ("par", _vp), ("out", _vp), ("out_size", _size),
        ("component", _vp), ("set_real", _vp), ("get_real", _vp), ("get_integer", _vp), ("do_step", _vp),
        ("vr_in", _vp), ("vr_out", _vp), ("n_out", _size), ("vr_status", _vp), ("fmi_out", _vp),
        ("io", ctypes.POINTER(PvfcIo)),
        ("x", _dbl * MAX_X), ("x_meas0", _dbl * MAX_X), ("have_meas0", _int),
        ("k", _long), ("failed_at", _long), ("failed_status", _int),
    ]


class PmRecords(ctypes.Structure):
    _fields_ = [("x", _vp), ("xm", _vp), ("sig", _vp), ("out", _vp), ("status", _vp)]


class CLoopError(RuntimeError):
    pass


def _casadi_fn(lib: ctypes.CDLL, name: str) -> tuple[int, np.ndarray, np.ndarray]:
    """Address of a CasADi-generated function and work arrays of the sizes it asks for."""
    work = getattr(lib, f"{name}_work")
    sizes = [ctypes.c_int() for _ in range(4)]
    work.argtypes = [ctypes.POINTER(ctypes.c_int)] * 4
    work(*[ctypes.byref(s) for s in sizes])
    _, _, sz_iw, sz_w = (max(s.value, 1) for s in sizes)
    return ctypes.cast(getattr(lib, name), _vp).value, np.zeros(sz_iw, dtype=np.intc), np.zeros(sz_w)


class CLoop:
    """Drives a controller backend (generated C or FMU) and the compiled plant from C, chunk by chunk."""

    def __init__(self, spec: RobotSpec, backend: ControllerBackend, bench_lib: Path, plant_lib: Path,
                 q0, dq0, p, h: float, wall, rows: int, io: IoModel | None = None):
        m, n = spec.nq, spec.nt
        if m > MAX_NQ or n > MAX_NT:  # the spec refuses more (MAX_LINKS, MAX_CABLES): a programming error
            raise CLoopError(f"the C master handles up to {MAX_NQ} joints and {MAX_NT} cables, robot {spec.name!r} "
                             f"has {m} and {n}")
        self.spec, self.backend, self.io, self.h = spec, backend, io, float(h)
        self.lib = ctypes.CDLL(str(bench_lib))
        self.lib.pm_run.argtypes = [ctypes.POINTER(PmLoop), ctypes.POINTER(PmRecords), _long, _int]
        self.lib.pm_run.restype = _int
        self._plant_lib = ctypes.CDLL(str(plant_lib))
        x0 = np.concatenate([np.asarray(q0, dtype=float), np.asarray(dq0, dtype=float)])
        self.x_meas0 = x0.copy()
        if io:
            io.sense(x0, self.x_meas0)
        self.init_status = backend.start(self.x_meas0, np.asarray(p, dtype=float), h, rows)
        self.n_sig = sum(signal_width(spec, size) for _, size in SIGNAL_LAYOUT)
        self._keep = []  # buffers the C struct points into

        def buf(a: np.ndarray) -> int:
            self._keep.append(a)
            return a.ctypes.data

        plant_fn, plant_iw, plant_w = _casadi_fn(self._plant_lib, plant_function_name(spec))
        sig_fn, sig_iw, sig_w = _casadi_fn(self._plant_lib, signals_function_name(spec))
        L = PmLoop(nq=m, nt=n, h=self.h, plant=plant_fn, plant_iw=buf(plant_iw), plant_w=buf(plant_w),
                   wall=buf(np.ascontiguousarray(wall, dtype=float)), signals=sig_fn, signals_iw=buf(sig_iw),
                   signals_w=buf(sig_w), p=buf(np.ascontiguousarray(p, dtype=float)), n_sig=self.n_sig,
                   n_pos=signal_width(spec, "space"),
                   k=0, failed_at=-1)
        binding = backend.c_binding()
        for key, value in binding.items():
            if key not in ("rec_out", "rec_status"):
                setattr(L, key, value)
        L.x[:2 * m] = list(x0)
        L.x_meas0[:2 * m] = list(self.x_meas0)
        L.have_meas0 = 1
        if io:
            L.io = ctypes.pointer(io.io)
        self.L = L
        self.x_rec = np.zeros((rows, 2 * m))
        self.xm_rec = np.zeros((rows, 2 * m)) if io else None
        self.sig_rec = np.zeros((rows, self.n_sig))
        self.R = PmRecords(x=self.x_rec.ctypes.data, xm=self.xm_rec.ctypes.data if io else None,
                           sig=self.sig_rec.ctypes.data, out=binding["rec_out"],
                           status=binding["rec_status"] or None)

    def run(self, k0: int, n: int, last: bool) -> Chunk:
        if k0 != self.L.k:
            raise CLoopError(f"chunks must be consecutive: asked for sample {k0}, the loop is at {self.L.k}")
        rc = self.lib.pm_run(ctypes.byref(self.L), ctypes.byref(self.R), n, int(last))
        if rc:
            what = (f"an FMI call returned status {rc}" if rc > 0 else
                    {-2: "the signal function failed", -3: "the plant step failed"}.get(rc, f"error {rc}"))
            raise CLoopError(f"the C master stopped at sample {self.L.failed_at} "
                             f"(t = {self.L.failed_at * self.h:g} s): {what}")
        m = self.spec.nq
        x = self.x_rec[:n]
        sig = self.sig_rec[:n]
        raw, col = {}, 0
        for name, size in SIGNAL_LAYOUT:
            width = signal_width(self.spec, size)
            raw[name] = sig[:, col:col + width].copy() if width > 1 else sig[:, col].copy()
            col += width
        xm = self.xm_rec[:n] if self.io else None
        return Chunk(k0=k0, t=(k0 + np.arange(n)) * self.h, q=x[:, :m].copy(), dq=x[:, m:].copy(),
                     outputs=self.backend.take(n), signals=raw,
                     q_meas=None if xm is None else xm[:, :m].copy(), dq_meas=None if xm is None else xm[:, m:].copy())

    def close(self) -> None:
        self.backend.close()
