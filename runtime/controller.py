"""The per-sample controller for real-time use from Python: one ctypes call per step.

It calls the generated ``P_step`` (the same function a firmware build calls)
on buffers allocated once, so a step allocates nothing and does no packing
beyond copying the caller's arrays in.
"""

from __future__ import annotations

import ctypes

import numpy as np

from runtime.errors import DIAG_UNWRITTEN, FATAL, fault_for, guard_detail
from runtime.library import Library


class Controller:
    """One controller instance with its own force-controller state.

    Parameters
    ----------
    lib : Library
        The loaded generated library.
    p_model, p_ctrl : array_like
        Model parameters and the packed controller vector (see ``runtime.resolve``).

    Examples
    --------
    >>> ctrl = Controller(lib, res.p_model, res.p_ctrl)      # doctest: +SKIP
    >>> tau = ctrl.step(meas, ref)                          # doctest: +SKIP
    """

    def __init__(self, lib: Library, p_model: np.ndarray, p_ctrl: np.ndarray):
        mf = lib.manifest
        self._lib = lib
        lay = mf.layouts
        self.params = np.concatenate([np.asarray(p_model, lib.dtype), np.asarray(p_ctrl, lib.dtype)])
        if self.params.size != mf.layouts["control"].size + len(mf.param_names):
            raise ValueError(f"p_model and p_ctrl must have {len(mf.param_names)} and "
                             f"{lay['control'].size} entries")
        self.meas = np.zeros(lay["measurement"].size, lib.dtype)
        self.ref = np.zeros(lay["reference"].size, lib.dtype)
        self.state = np.zeros(lay["state"].size, lib.dtype)
        self.tau = np.zeros(mf.n, lib.dtype)
        self.diag = np.zeros(lay["diagnostics"].size, lib.dtype)
        self.status = 0
        guard = lay["control"]["guard"]
        self._thresholds = self.params[len(mf.param_names) + guard.offset:len(mf.param_names) + guard.stop]
        self._guard = slice(lay["diagnostics"]["guard"].offset, lay["diagnostics"]["guard"].stop)
        f = getattr(lib._lib, f"{lib.name}_step")
        f.restype = ctypes.c_int
        self._call = f
        self._init, self._init_held = (getattr(lib._lib, f"{lib.name}_{f}") for f in ("init", "init_held"))
        self._init.restype = self._init_held.restype = None
        self._args = [a.ctypes.data_as(ctypes.c_void_p)
                      for a in (self.params, self.meas, self.ref, self.state, self.tau, self.diag)]

    def reset(self, tau_held: np.ndarray | None = None) -> None:
        """Reset the controller state: the next step is a first sample.

        Parameters
        ----------
        tau_held : array_like, optional
            The torque (n, N m) the drives hold now (``P_init_held``): the start takes over at
            it, bumplessly. By default (``P_init``) the start takes over at the model's holding
            torque.
        """
        if tau_held is None:
            self._init(self._args[3])
            return
        held = np.asarray(tau_held, dtype=self._lib.dtype)
        if held.shape != (self._lib.manifest.n,) or not np.all(np.isfinite(held)):
            raise ValueError(f"tau_held must be {self._lib.manifest.n} finite torques (N m), got {tau_held!r}")
        self._init_held(self._args[3], held.ctypes.data_as(ctypes.c_void_p))

    def step(self, meas: np.ndarray, ref: np.ndarray, t: float | None = None) -> np.ndarray:
        """tau for one sample; a view of an internal buffer, valid until the next call.

        Raises
        ------
        runtime.errors.ControllerFault
            On a fatal status; ``tau`` is then the safe output (zero).
        """
        self.meas[:] = meas
        self.ref[:] = ref
        self.status = self._call(*self._args)
        if self.status & FATAL:
            written = not self.status & DIAG_UNWRITTEN
            detail = guard_detail(self.status, self._thresholds, self.diag[self._guard] if written else None)
            raise fault_for(self.status, t, (f"{detail}; " if detail else "")
                            + f"meas={np.round(self.meas, 6).tolist()}")
        return self.tau
