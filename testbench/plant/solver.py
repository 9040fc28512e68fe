"""Model exchange: the master integrates an FMU's continuous state over each communication step, inputs held.

Methods (`SolverSettings.method`):
- `rk4`: the classic fixed-step Runge-Kutta method with `substeps` equal sub-steps per communication step (the
  BARC FMU's own co-simulation integrator: with substeps = ceil(h / max_internal_step) the two agree to
  round-off);
- `cvode`: SUNDIALS CVode (BDF, Newton iteration with a dense linear solver) as shipped with fmpy
  (`fmpy.sundials.CVodeSolver`), relative tolerance `rtol` (absolute: rtol times each state's nominal value),
  restarted at every communication point because the inputs jump there, and stopped exactly at the next one.

Events, where the FMU reports them: a time event (the FMU's next event time) ends an integration interval there;
a state event (an event indicator changes sign) is located by CVode's root finding, or for RK4 by bisecting the
sub-step that crossed it; a step event is completedIntegratorStep asking for one. At each the FMU goes through
event mode, its discrete-state iteration and back to continuous-time mode, and the integrator restarts from the
FMU's (possibly reset) state. An FMU that asks to terminate, or fails while being integrated, raises
`SimulationError` with its messages.
"""
from __future__ import annotations

import math
from ctypes import POINTER, c_double, c_void_p
from dataclasses import dataclass
from typing import Any

import numpy as np

from testbench.errors import SimulationError
from testbench.plant.fmi import FMUInstance

METHODS = ("rk4", "cvode")
_BISECTIONS = 60


@dataclass
class SolverSettings:
    """How the master integrates a model-exchange FMU (scenario key `plant.solver`)."""

    method: str = "rk4"
    """`rk4` (fixed step) or `cvode` (adaptive, SUNDIALS CVode from fmpy)."""
    substeps: int = 10
    """rk4: equal sub-steps per communication step."""
    rtol: float = 1e-6
    """cvode: relative tolerance (the absolute tolerance is rtol times each state's nominal value)."""
    max_step: float | None = None
    """cvode: largest internal step [s]; default the communication step."""

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.substeps < 1:
            raise ValueError(f"substeps must be at least 1, got {self.substeps}")
        if not self.rtol > 0:
            raise ValueError(f"rtol must be > 0, got {self.rtol}")
        if self.max_step is not None and not self.max_step > 0:
            raise ValueError(f"max_step must be > 0, got {self.max_step}")


def _pointer(a: np.ndarray) -> Any:
    return a.ctypes.data_as(POINTER(c_double))


class _NoInput:
    """fmpy's CVodeSolver re-applies its input signals in the root function; ours are held by the master."""

    def apply(self, t: float, **_: Any) -> None:
        pass


class ModelExchange:
    """Advances a model-exchange `FMUInstance` (initialized, in continuous-time mode) over communication steps."""

    def __init__(self, fmu: FMUInstance, settings: SolverSettings, next_event: float | None):
        self.fmu, self.settings, self.next_event = fmu, settings, next_event
        n = max(fmu.nx, 1)
        self._x, self._k = np.zeros(n), [np.zeros(n) for _ in range(4)]
        self._tmp, self._z, self._z_new = np.zeros(n), np.zeros(fmu.nz), np.zeros(fmu.nz)
        self._px, self._ptmp = _pointer(self._x), _pointer(self._tmp)
        self._pk = [_pointer(k) for k in self._k]
        self._pz, self._pz_new = _pointer(self._z), _pointer(self._z_new)
        self._cvode: Any = None
        self._error: SimulationError | None = None
        self.resync()

    def resync(self) -> None:
        """Take the FMU's state and event indicators as they are (after initialization or a restored state)."""
        if self.fmu.nx:
            self.fmu.get_states(self._px)
        if self.fmu.nz:
            self.fmu.event_indicators(self._pz)

    def advance(self, t: float, h: float) -> None:
        """Integrate from t to t + h (the FMU's inputs already set); the FMU holds the state at t + h."""
        end, eps = t + h, 1e-12 * max(1.0, abs(t + h))
        if self.settings.method == "cvode":
            if self._cvode is None:
                self._start_cvode(t, h)
            self._cvode.reset(t)
        while end - t > eps:
            stop = end
            time_event = self.next_event is not None and self.next_event < end - eps
            if time_event and self.next_event is not None:
                stop = max(self.next_event, t)
            t, state_event = (self._cvode_to if self._cvode is not None else self._rk4_to)(t, stop, h)
            if state_event or (time_event and abs(t - stop) <= eps):
                self._event(t)

    # --- RK4

    def _f(self, t: float, x: Any, dx: Any) -> None:
        fmu = self.fmu
        fmu.set_time(t)
        fmu.set_states(x)
        fmu.derivatives(dx)

    def _rk4(self, t: float, dt: float) -> None:
        """One RK4 step of dt from (t, self._x) into self._tmp."""
        x, tmp, (k1, k2, k3, k4), (p1, p2, p3, p4) = self._x, self._tmp, self._k, self._pk
        self._f(t, self._px, p1)
        np.add(x, 0.5 * dt * k1, out=tmp)
        self._f(t + 0.5 * dt, self._ptmp, p2)
        np.add(x, 0.5 * dt * k2, out=tmp)
        self._f(t + 0.5 * dt, self._ptmp, p3)
        np.add(x, dt * k3, out=tmp)
        self._f(t + dt, self._ptmp, p4)
        np.add(x, dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4), out=tmp)

    def _rk4_to(self, t: float, stop: float, h: float) -> tuple[float, bool]:
        """Fixed sub-steps of at most h / substeps from t to stop; returns early at a state event."""
        fmu, n_states = self.fmu, self.fmu.nx
        n = max(1, math.ceil((stop - t) / (h / self.settings.substeps) - 1e-9))
        dt = (stop - t) / n
        for k in range(n):
            t0, t1 = t + k * dt, (stop if k == n - 1 else t + (k + 1) * dt)
            if n_states:
                self._rk4(t0, t1 - t0)
            crossing = self._crossed(t1) if fmu.nz else False
            if crossing:
                t1 = self._locate(t0, t1)
            if n_states:
                self._x[:] = self._tmp
            fmu.set_time(t1)
            if n_states:
                fmu.set_states(self._px)
            if fmu.nz and not crossing:
                self._z[:] = self._z_new
            if fmu.completed_integrator_step() or crossing:
                return t1, True
        return stop, False

    def _crossed(self, t1: float) -> bool:
        """Whether an event indicator changes sign between the accepted point and (t1, self._tmp)."""
        fmu = self.fmu
        fmu.set_time(t1)
        if fmu.nx:
            fmu.set_states(self._ptmp)
        fmu.event_indicators(self._pz_new)
        return bool(np.any(np.sign(self._z_new) != np.sign(self._z)))

    def _locate(self, t0: float, t1: float) -> float:
        """Bisect [t0, t1] to the first sign change; leaves the state just after it in self._tmp."""
        lo, hi = 0.0, t1 - t0
        for _ in range(_BISECTIONS):
            if hi - lo <= 1e-13 * max(1.0, abs(t1)):
                break
            mid = 0.5 * (lo + hi)
            if self.fmu.nx:
                self._rk4(t0, mid)
            if self._crossed(t0 + mid):
                hi = mid
            else:
                lo = mid
        if self.fmu.nx:
            self._rk4(t0, hi)
        return t0 + hi

    # --- CVode

    def _start_cvode(self, t: float, step: float) -> None:
        from fmpy.sundials import CVodeSolver, cvode

        fmu = self.fmu
        self._cvode = CVodeSolver(
            nx=fmu.nx, nz=fmu.nz, get_x=self._guard(lambda p, n: fmu.get_states(p)),
            set_x=self._guard(lambda p, n: fmu.set_states(p)), get_dx=self._guard(lambda p, n: fmu.derivatives(p), n=fmu.nx),
            get_z=self._guard(lambda p, n: fmu.event_indicators(p), n=fmu.nz),
            get_nominals=self._guard(lambda p, n: fmu.nominals(p)), set_time=self._guard(fmu.set_time),
            input=_NoInput(), startTime=t, maxStep=self.settings.max_step or step,
            relativeTolerance=self.settings.rtol, maxNumSteps=100000)
        stop_time = cvode.sundials_cvode.CVodeSetStopTime
        stop_time.argtypes, stop_time.restype = [c_void_p, c_double], int
        self._stop_time = stop_time

    def _guard(self, function: Any, n: int = 0) -> Any:
        """A callback for CVode: an FMU failure is kept (raised after CVode returns) and poisons the result, since
        an exception cannot cross the C solver."""
        def call(*args: Any) -> None:
            try:
                function(*args)
            except SimulationError as exc:
                if self._error is None:
                    self._error = exc
                if n and args and not isinstance(args[0], float):
                    for i in range(n):
                        args[0][i] = math.nan
        return call

    def _cvode_to(self, t: float, stop: float, h: float) -> tuple[float, bool]:
        self._stop_time(self._cvode.cvode_mem, stop)
        try:
            _, roots, t_ret = self._cvode.step(t, stop)
        except Exception as exc:  # noqa: BLE001 (fmpy raises RuntimeError, or TypeError formatting a missing message)
            raise self._error or SimulationError(f"{self.fmu.path.name}: CVode failed between t={t:.6f} and "
                                                 f"t={stop:.6f}: {exc}") from None
        if self._error is not None:
            error, self._error = self._error, None
            raise error
        self.fmu.set_time(t_ret)
        state_event = bool(np.any(roots != 0))
        return t_ret, self.fmu.completed_integrator_step() or state_event

    # --- events

    def _event(self, t: float) -> None:
        """Handle an event at t and restart the integration from the FMU's state."""
        self.next_event = self.fmu.handle_event()
        self.resync()
        if self._cvode is not None:
            self._cvode.reset(t)
