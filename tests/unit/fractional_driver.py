"""The SOE recursion of ``vehicle.fractional`` driven step by step from Python, for the tests.

The vehicle runs the compiled step :func:`vehicle.fractional.soe_advance` in place inside its own
compiled loop. The tests (``test_fractional.py``) and ``bench/bench_fractional.py`` call it one
sample at a time instead, through a pure functional core (:func:`soe_init`, :func:`soe_step`:
state in, state out) and a stateful wrapper (:class:`SOEOperator`, ``step(x) -> (D^m x,
D^(m+1) x)``).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from vehicle.fractional import FloatArray, SOEKernel, SOEState, soe_advance

__all__ = ["SOEOperator", "soe_init", "soe_step"]


def _readonly(a: FloatArray) -> FloatArray:
    a.setflags(write=False)
    return a


def soe_init(kernel: SOEKernel, channels: int) -> SOEState:
    """Empty memory for ``channels`` signals; the next :func:`soe_step` is t = 0 (docs/fractional.md §4.4).

    Parameters
    ----------
    kernel : SOEKernel
    channels : int
        Number of independent channels (≥ 1), e.g. 5 for v_r.

    Returns
    -------
    SOEState
    """
    if isinstance(channels, bool) or not isinstance(channels, (int, np.integer)) or channels < 1:
        raise ValueError(f"channels must be an integer >= 1, got channels={channels!r}")
    ch = int(channels)
    return SOEState(n=0, Z=_readonly(np.zeros((ch, kernel.P + 6))))  # the layout of SOEState.Z


def soe_step(kernel: SOEKernel, state: SOEState, x: npt.ArrayLike) -> tuple[FloatArray, FloatArray, SOEState]:
    """One step of the online operators: (D^m x, D^(m+1) x) at t_n, RL sense (docs/fractional.md §4).

    Pure: ``state`` is not modified; the returned arrays are fresh. Cost and memory per step are
    independent of n (a recursion over the P modes per channel, :func:`soe_advance`).

    Parameters
    ----------
    kernel : SOEKernel
        Built for the same m and dt as the previous steps.
    state : SOEState
        Memory after n samples (from :func:`soe_init` or a previous call).
    x : array_like, shape (channels,)
        The sample x_n = x(t_n), t_n = n·dt (unit of x).

    Returns
    -------
    Dm : ndarray, shape (channels,)
        D^m x(t_n) = I^ν x(t_n), ν = −m, by the product trapezoid (§4.1; Diethelm, Ford & Freed
        2002). Unit of x times s^ν. 0 at n = 0.
    Dm1 : ndarray, shape (channels,)
        RL D^(m+1) x(t_n), order a = m + 1: BDF2 of I^ν(x − x_0) plus x_0 t^{−a}/Γ(1−a) (§4.2);
        backward Euler at n = 1. Unit of x times s^−a. At n = 0: 0 where x_0 = 0 and NaN where
        x_0 ≠ 0 (the RL derivative is infinite there; never feed it to an observer).
    state : SOEState
        Memory after n + 1 samples.

    Raises
    ------
    ValueError
        If ``x`` does not have shape (channels,).
    """
    if np.shape(x) != state.x0.shape:
        raise ValueError(f"x must have shape {state.x0.shape}, got {np.shape(x)}")
    z = state.Z.copy()
    dm, dm1 = np.empty(z.shape[0]), np.empty(z.shape[0])
    soe_advance(z, state.n, np.asarray(x, dtype=np.float64), kernel.packed, dm, dm1)
    return dm, dm1, SOEState(state.n + 1, _readonly(z))


class SOEOperator:
    """Streaming RL operators D^m and D^(m+1), −1 < m < 0, for a vector of channels.

    A thin stateful wrapper around :func:`soe_step` (docs/fractional.md §4; docs/math.md §4.2): it holds a
    :class:`SOEKernel` and the current :class:`SOEState`.

    Parameters
    ----------
    m : float
        Order, −1 < m < 0: ``step`` returns the integral of order −m and the derivative of order
        m + 1.
    dt : float
        Fixed time step (s); the first call of ``step`` is t = 0, the k-th is t = (k − 1)·dt.
    horizon : float
        Longest time (s) for which the kernel error bound holds (≥ run length).
    eps : float, optional
        Relative SOE kernel error (default 1e-9).
    channels : int, optional
        Number of channels; if omitted, taken from the first sample.

    Examples
    --------
    >>> op = SOEOperator(m=-0.5, dt=0.01, horizon=10.0)
    >>> for k in range(101):
    ...     i_half, d_half = op.step(np.array([1.0]))
    >>> round(float(i_half[0]), 6), round(2 * (1.0 / np.pi) ** 0.5, 6)  # I^0.5 1 = 2 sqrt(t/pi)
    (1.128379, 1.128379)
    """

    def __init__(
        self, m: float, dt: float, horizon: float, eps: float = 1e-9, channels: int | None = None
    ) -> None:
        self.kernel = SOEKernel.build(m, dt, horizon, eps)
        self._channels = channels
        self.state: SOEState | None = None if channels is None else soe_init(self.kernel, channels)

    @property
    def integral_order(self) -> float:
        """ν = −m > 0, the order of the first output."""
        return self.kernel.integral_order

    @property
    def derivative_order(self) -> float:
        """a = m + 1 ∈ (0, 1), the order of the second output."""
        return self.kernel.derivative_order

    @property
    def n(self) -> int:
        """Number of samples consumed so far."""
        return 0 if self.state is None else self.state.n

    @property
    def t(self) -> float:
        """Time (s) of the next sample, n·dt."""
        return self.n * self.kernel.dt

    def reset(self) -> None:
        """Forget the history; the next ``step`` is t = 0 again."""
        self.state = None if self._channels is None else soe_init(self.kernel, self._channels)

    def step(self, x: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Consume x(t_n) and return (D^m x(t_n), RL D^(m+1) x(t_n)); see :func:`soe_step`.

        Parameters
        ----------
        x : array_like, shape (channels,)
            Sample at the next time step.

        Returns
        -------
        tuple of ndarray
            The integral of order −m and the RL derivative of order m + 1, one value per channel.
        """
        state = self.state
        if state is None:
            shape = np.shape(x)
            if len(shape) != 1:
                raise ValueError(f"x must be a 1-D array (one value per channel), got shape {shape}")
            state = soe_init(self.kernel, shape[0])
        dm, dm1, self.state = soe_step(self.kernel, state, x)
        return dm, dm1
