"""One compiled step of the loop's pieces over a whole batch, for tests that call them from Python:
the encoder's measurement (:func:`pinvsc.control.sensors.measure_k`) and the control step
(:func:`pinvsc.sim.kernels.control_k`). The simulation loop calls the per-run pieces itself."""

from numba import njit

from pinvsc.control.sensors import measure_k
from pinvsc.sim.kernels import control_k


@njit(cache=True)
def measure(X, N, mode, resolution, alpha, noise, period, Mt, Z, first):
    """:func:`measure_k` of every run k."""
    for k in range(X.shape[1]):
        measure_k(X, N, mode, resolution, alpha, noise, period, Mt, Z, first, k)


_CONTROL_STEPS: dict = {}


def control_kernel(law, measured: bool = True):
    """The control step of every run for one ``law`` (compiled once per law and process)."""
    step = _CONTROL_STEPS.get((law, measured))
    if step is None:
        @njit
        def step(theta_r, theta_rd, Mt, P, G, S, O, alive, C, A, period, B, slot, ff_now, ff_ahead, band):
            for k in range(C.shape[1]):
                control_k(law, measured, theta_r, theta_rd, Mt, P, G, S, O, alive, C, A, period, B, slot, k,
                          ff_now, ff_ahead, band)

        _CONTROL_STEPS[(law, measured)] = step
    return step
