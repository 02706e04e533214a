"""Load a generated shared library and call its functions through ctypes.

The library is found by its structure name in ``build/`` (a checkout's ``make
build``) or in the cache (:mod:`runtime.paths`); the manifest beside the C
sources gives its layouts. A library whose stamped hash differs from what the
current generator would produce is refused.
"""

from __future__ import annotations

import contextlib
import ctypes
import fcntl  # the build lock: POSIX, as the loop's clock_nanosleep and the C build are
import json
import os
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from codegen.layout import Layout
from codegen.spec import Structure, model_hash
from runtime import paths
from runtime.build import SUFFIX, BuildError, build_library, intact, source_digest

# casadi_real of each build of a library (runtime.build.SUFFIX names their files).
PRECISIONS = {"double": (np.float64, SUFFIX["double"]), "float": (np.float32, SUFFIX["float"])}


class LibraryError(RuntimeError):
    """A generated library that is missing, stale or does not match the config."""


def _ptr(a: np.ndarray) -> ctypes.Array | ctypes._Pointer:
    return a.ctypes.data_as(ctypes.POINTER(np.ctypeslib.as_ctypes_type(a.dtype)))


class CasadiFunction:
    """One generated CasADi function with preallocated argument and work buffers.

    Calling it copies the inputs into owned buffers and returns views of owned
    output buffers, so a real-time loop does no allocation per call.
    """

    def __init__(self, lib: ctypes.CDLL, name: str, dtype: type = np.float64):
        self.name = name
        c_real_p = ctypes.POINTER(np.ctypeslib.as_ctypes_type(dtype))
        self._f = getattr(lib, name)
        self._f.restype = ctypes.c_int
        n_in = getattr(lib, f"{name}_n_in")
        n_out = getattr(lib, f"{name}_n_out")
        n_in.restype = n_out.restype = ctypes.c_longlong
        sparsity = getattr(lib, f"{name}_sparsity_in"), getattr(lib, f"{name}_sparsity_out")
        for s in sparsity:
            s.restype = ctypes.POINTER(ctypes.c_longlong)
            s.argtypes = [ctypes.c_longlong]

        def dense_size(sp) -> int:
            rows, cols = sp[0], sp[1]
            return int(rows * cols)

        self.inputs = [np.zeros(dense_size(sparsity[0](i)), dtype) for i in range(n_in())]
        self.outputs = [np.zeros(dense_size(sparsity[1](i)), dtype) for i in range(n_out())]
        sizes = [ctypes.c_longlong() for _ in range(4)]
        getattr(lib, f"{name}_work")(*[ctypes.byref(s) for s in sizes])
        sz_arg, sz_res, sz_iw, sz_w = (max(s.value, 1) for s in sizes)
        self._iw = np.zeros(sz_iw, dtype=np.int64)
        self._w = np.zeros(sz_w, dtype)
        self._arg = (c_real_p * sz_arg)(*[_ptr(a) for a in self.inputs])
        self._res = (c_real_p * sz_res)(*[_ptr(a) for a in self.outputs])
        self._iw_p = self._iw.ctypes.data_as(ctypes.POINTER(ctypes.c_longlong))
        self._w_p = _ptr(self._w)

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        for buf, a in zip(self.inputs, args, strict=True):
            buf[:] = np.ravel(a, order="F")
        if self._f(self._arg, self._res, self._iw_p, self._w_p, 0):
            raise LibraryError(f"{self.name} returned an evaluation error")
        return self.outputs


@dataclass(frozen=True)
class Manifest:
    """What the generator wrote beside the C code: dimensions and layouts."""

    name: str
    model_hash: str
    n: int
    m: int
    n_x: int
    n_xc: int
    alpha: tuple[int, ...]
    sigma: tuple[int, ...]
    param_names: tuple[str, ...]
    layouts: dict[str, Layout]

    @classmethod
    def read(cls, path: Path) -> "Manifest":
        d = json.loads(path.read_text())
        return cls(name=d["name"], model_hash=d["model_hash"], n=d["n"], m=d["m"], n_x=d["n_x"],
                   n_xc=d["n_xc"], alpha=tuple(d["alpha"]), sigma=tuple(d["sigma"]),
                   param_names=tuple(d["param_names"]),
                   layouts={k: Layout.from_json(v) for k, v in d["layouts"].items()})


class Library:
    """A loaded generated library for one structure."""

    def __init__(self, structure: Structure, generated: Path | None = None, build: Path | None = None,
                 precision: str = "double"):
        if precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {sorted(PRECISIONS)}, got {precision!r}")
        generated = paths.GENERATED if generated is None else generated
        build = paths.build_dir() if build is None else build
        dtype, suffix = PRECISIONS[precision]
        self.precision, self.dtype = precision, dtype
        name = structure.name
        manifest_path = generated / f"{name}.json"
        so_path = build / f"lib{name}{suffix}.so"
        if not manifest_path.exists():
            raise LibraryError(f"no generated code for {name} in {generated}: run `make generate`")
        self.manifest = Manifest.read(manifest_path)
        expected = model_hash(structure)
        if self.manifest.model_hash != expected:
            raise LibraryError(f"{manifest_path.name} was generated for model {self.manifest.model_hash}, "
                               f"the current generator gives {expected}: run `make generate`")
        if not so_path.exists():
            raise LibraryError(f"{so_path} is missing: run `make build`")
        try:
            self._lib = ctypes.CDLL(str(so_path))
        except OSError as exc:
            raise LibraryError(f"cannot load {so_path} ({exc}): run `make build`") from None
        try:
            stamp = getattr(self._lib, f"{name}_model_hash")
        except AttributeError:
            raise LibraryError(f"{so_path.name} is not a library of {name} (it has no {name}_model_hash): "
                               "run `make build`") from None
        stamp.restype = ctypes.c_char_p
        if stamp().decode() != expected:
            raise LibraryError(f"{so_path.name} was built for model {stamp().decode()}, "
                               f"not {expected}: run `make generate build`")
        built_from = getattr(self._lib, f"{name}_source_digest")
        built_from.restype = ctypes.c_char_p
        if built_from().decode() != source_digest(name, generated):
            raise LibraryError(f"{so_path.name} was built from C sources that differ from {generated}: "
                               "run `make build`")
        self.name, self.structure, self.generated = name, structure, generated
        for short in ("controller", "controller_steady", "plant_rk4", "plant_output", "sample", "sample_steady",
                      "constraint", "static_theta", "joint_diagonals"):
            setattr(self, short, CasadiFunction(self._lib, f"{name}_{short}", dtype))
        # A URDF arm's library also has its rigid-body model (M, h, the tool's pose) for checks.
        self.rigid_body = (CasadiFunction(self._lib, f"{name}_rigid_body", dtype)
                           if hasattr(self._lib, f"{name}_rigid_body") else None)
        # A plant with a contact model also has its signals (slip, friction, Painleve margin, rate).
        self.contact_signals = self.contact_signals_map = None
        if hasattr(self._lib, f"{name}_contact_signals"):
            self.contact_signals = CasadiFunction(self._lib, f"{name}_contact_signals", dtype)
            self.contact_signals_map = CasadiFunction(self._lib, f"{name}_contact_signals_map", dtype)
        self._simulate = getattr(self._lib, f"{name}_simulate")
        self._simulate.restype = ctypes.c_int
        self._fuses = getattr(self._lib, f"{name}_fuses")
        self._fuses.restype = ctypes.c_int
        self.path = so_path

    def phi_J(self, q: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """phi(q) (m) and J(q) (n x m), copied out of the C buffers; a
        :data:`codegen.motion.ConstraintFn`."""
        phi, J = self.constraint(q, p)
        return phi.copy(), J.reshape(self.manifest.n, self.manifest.m, order="F").copy()

    def fuses(self, p_hw: np.ndarray) -> bool:
        """Whether :meth:`simulate` runs each sample fused for this simulated hardware (it is ideal)."""
        return bool(self._fuses(_ptr(np.ascontiguousarray(p_hw, dtype=self.dtype))))

    def simulate(self, n_steps: int, substeps: int, x0: np.ndarray, xk0: np.ndarray, hw0: np.ndarray,
                 ref: np.ndarray, p_plant: np.ndarray, p_model: np.ndarray,
                 p_ctrl: np.ndarray, p_sim: np.ndarray, p_hw: np.ndarray, *, k0: int = 0, seed: int = 0,
                 fuse: bool = True) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Run the closed loop for ``n_steps`` samples inside C, in one call.

        ``xk0`` and ``hw0`` are the controller's and the simulated hardware's
        states (zeros at the start of a run); ``k0`` is the global index of the
        first sample and ``seed`` the sensor noise's, so that a run split into
        calls is bit-identical to one call. With ideal hardware in ``p_hw``,
        ``fuse`` runs each sample as one generated function (``*_sample``), with
        the same bits as the sample taken apart (``fuse=False``), only sooner.

        Returns
        -------
        status : int
            The union of all status bits seen (see ``*_api.h``); fatal ones stop the run.
        log : ndarray, shape (n_done, NLOG)
            Rows actually completed; a stopped run keeps what it computed.
        row_status : ndarray of int, shape (n_done,)
            Each logged sample's controller status.
        x, xk, hw : ndarray
            The final plant, controller and hardware states.
        """
        mf = self.manifest
        lay = mf.layouts
        n_log = lay["log"].size
        arrays = [np.ascontiguousarray(a, dtype=self.dtype)
                  for a in (x0, xk0, hw0, ref, p_plant, p_model, p_ctrl, p_sim, p_hw)]
        if arrays[3].shape != (n_steps, lay["reference"].size):
            raise ValueError(f"ref must have shape ({n_steps}, {lay['reference'].size}), got {arrays[3].shape}")
        log = np.empty((n_steps, n_log), dtype=self.dtype)  # only the n_done rows written are returned
        x = np.zeros(mf.n_x, self.dtype)
        xk = np.zeros(lay["state"].size, self.dtype)
        hw = np.zeros(lay["hardware_state"].size, self.dtype)
        row_status = np.zeros(n_steps, dtype=np.intc)
        n_done = ctypes.c_longlong()
        status = self._simulate(ctypes.c_longlong(n_steps), ctypes.c_longlong(substeps), ctypes.c_longlong(k0),
                                ctypes.c_ulonglong(seed), ctypes.c_int(int(fuse)), *[_ptr(a) for a in arrays],
                                _ptr(log), _ptr(x),
                                _ptr(xk), _ptr(hw), ctypes.byref(n_done),
                                row_status.ctypes.data_as(ctypes.POINTER(ctypes.c_int)))
        k = n_done.value
        return status, log[:k], row_status[:k], x, xk, hw


def load(structure: Structure, precision: str = "double", say=None) -> Library:
    """The library for ``structure``: committed and built, or generated and built on demand.

    In a checkout, a committed structure loads from ``make build``'s ``build/``.
    Otherwise the library is built into the cache (:func:`runtime.paths.cache_dir`)
    under ``<model hash>/``, once, with the Makefile's flags: from the committed
    C (an installed copy), or from C generated there first (a new robot or split).

    Parameters
    ----------
    say : callable, optional
        Receives one-line progress messages (default: print to stderr).
    """
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {sorted(PRECISIONS)}, got {precision!r}")
    committed = (paths.GENERATED / f"{structure.name}.json").exists()
    if committed and paths.CHECKOUT is not None:
        return Library(structure, precision=precision)
    say = say or (lambda msg: print(msg, file=sys.stderr, flush=True))
    where = paths.cache_dir() / model_hash(structure)
    with _building(where):
        return _load_or_build(structure, precision, where, committed, say)


@contextlib.contextmanager
def _building(where: Path):
    """One process at a time on a cache entry (an advisory lock beside it): two that need the same
    new library, a sweep's workers or two runs of one config, build it once, and neither reads
    the other's half-written files or moves them aside as damaged."""
    where.parent.mkdir(parents=True, exist_ok=True)
    with open(where.with_name(f"{where.name}.lock"), "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _load_or_build(structure: Structure, precision: str, where: Path, committed: bool, say) -> Library:
    # A damaged, foreign or half-built entry (or C a killed generation left) is built once afresh.
    healable = (LibraryError, ValueError, KeyError, OSError) + (() if committed else (BuildError,))
    try:
        return _load_cached(structure, precision, where, committed, say)
    except healable as exc:
        say(f"the cached {structure.name} in {where} cannot be used ({_first_line(exc)}): building it afresh")
        _discard(where)
    except BuildError as exc:  # the committed C does not build here: no rebuild would change that
        raise LibraryError(str(exc)) from None
    try:
        return _load_cached(structure, precision, where, committed, say)
    except BuildError as exc:
        raise LibraryError(str(exc)) from None
    except (LibraryError, ValueError, KeyError, OSError) as exc:
        advice = ("reinstall fjr-codegen, whose committed C it was built from" if committed and paths.CHECKOUT is None
                  else f"check that {where.parent} is writable and has space")
        raise LibraryError(f"{structure.name}: built afresh into {where}, it still cannot be used "
                           f"({_first_line(exc)}); {advice}") from None


def _first_line(exc: BaseException) -> str:
    """Why an entry cannot be used, without the checkout's advice (`make build` repairs build/, not a cache)."""
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0].split(": run `make")[0]


def _discard(where: Path) -> None:
    """Move a bad cache entry aside, then remove it: a Dask worker that still maps its library
    keeps a valid file, and the rebuild writes into a fresh directory."""
    if where.exists():
        aside = where.with_name(f"{where.name}.discarded-{os.getpid()}-{time.monotonic_ns()}")
        os.replace(where, aside)
        shutil.rmtree(aside, ignore_errors=True)


def _load_cached(structure: Structure, precision: str, where: Path, committed: bool, say) -> Library:
    """The library under ``where``, generated (unless committed) and built first if it is not there whole."""
    gen, lib_dir = (paths.GENERATED if committed else where / "gen"), where / "lib"
    so_path = lib_dir / f"lib{structure.name}{SUFFIX[precision]}.so"
    if so_path.exists() and not intact(so_path):
        raise LibraryError(f"{so_path.name} is not the file its build wrote (truncated or overwritten)")
    # Judged before it is loaded: a process cannot load a second file at a path it has loaded
    # (the loader hands back the first), so a foreign library must never be opened.
    if so_path.exists() and not all(mark in so_path.read_bytes() for mark in
                                    (model_hash(structure).encode(), f"{structure.name}_model_hash".encode())):
        raise LibraryError(f"{so_path.name} is not a library of {structure.name} at model {model_hash(structure)}")
    if not so_path.exists():
        start = time.perf_counter()
        if not committed and not (gen / f"{structure.name}.json").exists():
            from codegen.emit import generate  # only needed when there is nothing committed

            say(f"no generated code for {structure.name}: generating it into {gen} ...")
            generate(structure, gen)
        say(f"compiling {structure.name} into {lib_dir} ...")
        build_library(structure.name, gen, lib_dir, precision)
        say(f"built {structure.name} in {time.perf_counter() - start:.1f} s")
    return Library(structure, generated=gen, build=lib_dir, precision=precision)
