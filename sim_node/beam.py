"""Sample-by-sample stepping of the reduced beam model (a continuous state-space system).

The reduced model ``x' = A x + B u, y = C x + D u`` (inputs: base acceleration z1'' [m/s^2]
and actuator voltage V_a [V]; outputs: e.g. tip displacement z2 [m] and sensor charge [C],
as stored in the model file) is discretised exactly for inputs held constant over each
sample (zero-order hold): the actuator voltage comes from a DAC, which holds.
"""
import math

import numpy as np
import scipy.linalg


def _matrix(name, value, shape):
    """``value`` as a finite float matrix of ``shape`` (None = any), or ValueError."""
    m = np.array(value, dtype=float, ndmin=2)
    if m.ndim != 2 or any(want is not None and got != want
                          for got, want in zip(m.shape, shape)):
        want = tuple('any' if s is None else s for s in shape)
        raise ValueError(f'{name} must have shape {want}, got {m.shape}')
    if not np.all(np.isfinite(m)):
        raise ValueError(f'{name} must be finite')
    return m


class ReducedBeam:
    """Zero-order-hold discretisation of a continuous LTI model, stepped one sample at a time.

    Parameters
    ----------
    A : array_like, shape (n_states, n_states)
        State matrix [1/s].
    B : array_like, shape (n_states, n_in)
        Input matrix.
    C : array_like, shape (n_out, n_states)
        Output matrix.
    D : array_like, shape (n_out, n_in)
        Feed-through matrix.
    sample_rate_hz : float
        Sampling rate [Hz], > 0.

    Notes
    -----
    With T the sample period, ``expm([[A, B], [0, 0]] T) = [[Ad, Bd], [0, I]]`` gives the
    exact update for a held input: ``x[k+1] = Ad x[k] + Bd u[k]``. The output is
    ``y[k] = C x[k] + D u[k]``. The model starts (and :meth:`reset` returns it) at x = 0.
    """

    def __init__(self, A, B, C, D, sample_rate_hz):
        A = _matrix('A', A, (None, None))
        n = A.shape[0]
        if A.shape != (n, n):
            raise ValueError(f'A must be square, got shape {A.shape}')
        B = _matrix('B', B, (n, None))
        C = _matrix('C', C, (None, n))
        D = _matrix('D', D, (C.shape[0], B.shape[1]))
        if not (isinstance(sample_rate_hz, (int, float)) and math.isfinite(sample_rate_hz)
                and sample_rate_hz > 0):
            raise ValueError(f'sample_rate_hz must be a finite number > 0, '
                             f'got {sample_rate_hz!r}')
        self.sample_rate_hz = float(sample_rate_hz)
        n_in = B.shape[1]
        augmented = np.zeros((n + n_in, n + n_in))
        augmented[:n, :n] = A
        augmented[:n, n:] = B
        phi = scipy.linalg.expm(augmented / self.sample_rate_hz)
        # Contiguous copies: a product with a view of phi costs twice as much, same bits.
        self.Ad = np.ascontiguousarray(phi[:n, :n])
        self.Bd = np.ascontiguousarray(phi[:n, n:])
        self.C = C
        self.D = D
        self._x = np.zeros(n)
        # Buffers of the per-sample path: the inputs and the two products of each update.
        # Written with out=, the products are the same matmul calls on the same arrays, so
        # the same bits, without an allocation each.
        self._u = np.zeros(n_in)
        self._y_x, self._y_u = np.empty(C.shape[0]), np.empty(C.shape[0])
        self._x_x, self._x_u = np.empty(n), np.empty(n)

    @property
    def n_states(self):
        """Number of states."""
        return self.Ad.shape[0]

    @property
    def n_inputs(self):
        """Number of inputs."""
        return self.Bd.shape[1]

    @property
    def n_outputs(self):
        """Number of outputs."""
        return self.C.shape[0]

    @property
    def state(self):
        """Copy of the state x[k], shape (n_states,)."""
        return self._x.copy()

    def reset(self, state=None):
        """Set the state to zero, or to ``state`` (shape (n_states,))."""
        if state is None:
            self._x = np.zeros(self.n_states)
            return
        x = np.asarray(state, dtype=float)
        if x.shape != (self.n_states,):
            raise ValueError(f'state must have shape ({self.n_states},), got {x.shape}')
        self._x = x.copy()

    def step(self, u):
        """Output y[k] = C x[k] + D u[k], then advance x to x[k+1].

        Parameters
        ----------
        u : array_like, shape (n_in,)
            Inputs u[k], held over the sample.

        Returns
        -------
        numpy.ndarray, shape (n_out,)
        """
        u = np.asarray(u, dtype=float)
        if u.shape != (self.n_inputs,):
            raise ValueError(f'u must have shape ({self.n_inputs},), got {u.shape}')
        return self._advance(u)

    def simulate(self, U):
        """Run :meth:`step` over a block of inputs; bit-identical to repeated steps.

        Parameters
        ----------
        U : array_like, shape (n_samples, n_in)
            Inputs, one row per sample.

        Returns
        -------
        numpy.ndarray, shape (n_samples, n_out)
        """
        U = np.asarray(U, dtype=float)
        if U.ndim != 2 or U.shape[1] != self.n_inputs:
            raise ValueError(f'U must have shape (n_samples, {self.n_inputs}), got {U.shape}')
        Y = np.empty((U.shape[0], self.n_outputs))
        for k, u in enumerate(U):
            Y[k] = self._advance(u)
        return Y

    def output(self, u):
        """y[k] = C x[k] + D u without advancing (sample the outputs before the answer)."""
        return self._output(self._inputs(u)).copy()

    def advance(self, u):
        """x[k+1] = Ad x[k] + Bd u, ``u`` held over the sample."""
        self._update(self._inputs(u))

    # The per-sample path of the rig: ``u`` is a float64 array of shape (n_in,), read as
    # is (what output() and advance() make of any array_like), so nothing is converted.
    def output_floats(self, u):
        """:meth:`output` of the array ``u``, as a list of floats."""
        return self._output(u).tolist()

    def advance_array(self, u):
        """:meth:`advance` with the array ``u``."""
        self._update(u)

    def _inputs(self, u):
        """``u`` in the input buffer (what ``np.asarray(u, dtype=float)`` holds)."""
        self._u[:] = u
        return self._u

    def _advance(self, u):
        # The single arithmetic path shared by step(), simulate(), output() and advance(),
        # so all give the same bits (a batched matrix product would sum in another order).
        y = self._output(u).copy()
        self._update(u)
        return y

    # ndarray.dot calls the BLAS matrix-vector product as np.matmul does (the same bits:
    # test/sim_node/test_beam.py) at a third of matmul's cost per call (0.65 against
    # 1.6 us here), a quarter of a rig loop period's beam.
    def _output(self, u):
        """C x + D u, in a buffer overwritten by the next call."""
        self.C.dot(self._x, out=self._y_x)
        self.D.dot(u, out=self._y_u)
        return np.add(self._y_x, self._y_u, out=self._y_x)

    def _update(self, u):
        self.Ad.dot(self._x, out=self._x_x)
        self.Bd.dot(u, out=self._x_u)
        np.add(self._x_x, self._x_u, out=self._x)
