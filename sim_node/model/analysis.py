"""Modal analysis, core shear strain and frequency responses of the assembled model.

The plant is  [z2; Q_s] = G(s) [z1''; V_a]  with z2 the tip deflection relative to the base
(m), Q_s the sensor charge with the sensor short-circuited (C), z1'' the base acceleration
(m/s^2) and V_a the actuator voltage (V). In relative coordinates the base acceleration loads
the structure with -M r z1'' (r: rigid translation); the actuator with theta_a V_a.
The charge amplifier turns Q_s into V_s = -R_f s / (R_f C_f s + 1) Q_s.
"""
import dataclasses

import numpy as np
import scipy.linalg

from . import fe

INPUT_NAMES = ('base_acceleration', 'actuator_voltage')
INPUT_UNITS = ('m/s^2', 'V')


@dataclasses.dataclass(frozen=True)
class Modes:
    """Short-circuit modes, ascending.

    Attributes
    ----------
    omega_rad_s : ndarray, shape (k,)
    shapes : ndarray, shape (n, k)
        Mass-normalised (Phi^T M Phi = I, units 1/sqrt(kg) per DOF unit), signed so that
        the tip deflection is >= 0.
    """

    omega_rad_s: np.ndarray
    shapes: np.ndarray

    @property
    def frequencies_hz(self):
        return self.omega_rad_s / (2 * np.pi)


@dataclasses.dataclass(frozen=True)
class ModalPlant:
    """Modal form of the plant z2, Q_s <- z1'', V_a.

    Attributes
    ----------
    omega_rad_s, damping_ratios : ndarray, shape (k,)
    b_modal : ndarray, shape (k, 2)
        Modal participation of the inputs (Phi^T [-M r, theta_a]).
    c_modal : ndarray, shape (2, k)
        Outputs per modal coordinate ([Phi_tip; theta_s^T Phi]).
    static : ndarray, shape (2, 2)
        Exact static gain (K^-1 solve, all modes): [[m per m/s^2, m/V], [C per m/s^2, C/V]].
    """

    omega_rad_s: np.ndarray
    damping_ratios: np.ndarray
    b_modal: np.ndarray
    c_modal: np.ndarray
    static: np.ndarray

    def residual(self, n_modes):
        """Static residual of the modes above ``n_modes``, shape (2, 2) (same units as static)."""
        kept = self.c_modal[:, :n_modes] / self.omega_rad_s[:n_modes] ** 2
        return self.static - kept @ self.b_modal[:n_modes]

    def mode_static(self, i):
        """Static contribution of mode i (0-based), shape (2, 2)."""
        return np.outer(self.c_modal[:, i], self.b_modal[i]) / self.omega_rad_s[i] ** 2


def check_n_modes(n_modes, available, name='n_modes'):
    """ValueError unless 1 <= n_modes <= available (the modes the model has)."""
    if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) \
            or not 1 <= n_modes <= available:
        raise ValueError(f'{name} must be in 1..{available} (the modes of the model), '
                         f'got {n_modes}')


def lowest_eigenvalues(k, m, n_modes=None):
    """Lowest generalised eigenvalues of (k, m), ascending, and mass-normalised vectors.

    Solved as the inverse problem m phi = mu k phi (mu = 1/lambda, Cholesky of k): the low
    modes are then the dominant ones and get full relative precision (~1e-12), while the
    direct problem k phi = lambda m phi leaves them with absolute errors ~ eps lambda_max,
    i.e. relative noise ~1e-7 on f1 for this mesh.

    Parameters
    ----------
    k, m : ndarray, shape (n, n)
        Symmetric positive definite stiffness and mass.
    n_modes : int, optional
        How many (all by default).

    Returns
    -------
    lam : ndarray, shape (n_modes,)
        Eigenvalues omega^2 (rad^2/s^2).
    phi : ndarray, shape (n, n_modes)
        Phi^T m Phi = I.
    """
    n = k.shape[0]
    n_modes = n if n_modes is None else n_modes
    check_n_modes(n_modes, n)
    mu, phi = scipy.linalg.eigh(m, k, subset_by_index=[n - n_modes, n - 1], check_finite=False)
    mu, phi = mu[::-1], phi[:, ::-1]
    return 1 / mu, phi / np.sqrt(mu)


def modes(model, n_modes=None):
    """Short-circuit modes (both piezos shorted, V = 0) of an :class:`fe.FEModel`.

    Parameters
    ----------
    model : fe.FEModel
    n_modes : int, optional
        Lowest modes to return; all by default (needed by FRFs and EMCC).

    Returns
    -------
    Modes
    """
    lam, phi = lowest_eigenvalues(model.K, model.M, n_modes)
    sign = np.where(phi[model.tip_index] < 0, -1.0, 1.0)
    return Modes(np.sqrt(lam), phi * sign)


def modal_plant(model, damping, md=None):
    """Modal plant of a model with an actuator and a sensor patch.

    Parameters
    ----------
    model : fe.FEModel
        Must contain 'actuator' and 'sensor' patches.
    damping : config.Damping
    md : Modes, optional
        Precomputed modes of ``model``.
    """
    md = modes(model) if md is None else md
    forces = np.column_stack([-model.base_inertia_kg, model.patches['actuator'].theta])
    outputs = np.vstack([np.eye(model.n_dofs)[model.tip_index], model.patches['sensor'].theta])
    static = outputs @ scipy.linalg.solve(model.K, forces, assume_a='pos')
    zeta = np.array(damping.ratios(len(md.omega_rad_s)))
    return ModalPlant(md.omega_rad_s, zeta, md.shapes.T @ forces, outputs @ md.shapes, static)


def charge_amplifier(s, ca):
    """Charge-amplifier transfer V_s/Q = -R_f s / (R_f C_f s + 1) (V/C) at complex s (rad/s)."""
    rf, cf = ca.feedback_resistance_ohm, ca.feedback_capacitance_f
    return -rf * s / (rf * cf * s + 1)


def frf(plant, freqs_hz, ca, n_modes=None, residual=True):
    """MIMO frequency response [z2; V_s] = H [z1''; V_a].

    Parameters
    ----------
    plant : ModalPlant
    freqs_hz : array_like, shape (f,)
    ca : config.ChargeAmplifier
    n_modes : int, optional
        Retained modes; all modes (the full model) by default.
    residual : bool
        Add the static residual of the dropped modes (feedthrough).

    Returns
    -------
    ndarray, complex, shape (f, 2, 2)
        H[:, 0, 0] (m per m/s^2), H[:, 0, 1] (m/V), H[:, 1, 0] (V per m/s^2), H[:, 1, 1] (V/V).
    """
    n = len(plant.omega_rad_s) if n_modes is None else n_modes
    w = 2 * np.pi * np.asarray(freqs_hz, dtype=float)
    wi, zi = plant.omega_rad_s[:n], plant.damping_ratios[:n]
    den = wi**2 - w[:, None] ** 2 + 2j * zi * wi * w[:, None]
    g = np.einsum('ok,fk,ki->foi', plant.c_modal[:, :n], 1 / den, plant.b_modal[:n])
    if residual and n < len(plant.omega_rad_s):
        g = g + plant.residual(n)
    g[:, 1, :] *= charge_amplifier(1j * w, ca)[:, None]
    return g


def h0_v_per_v(plant, ca):
    """Static H22 with the pass-band charge-amplifier gain -1/C_f (V/V).

    The real charge amplifier high-passes H22 to 0 at DC (R_f); the PPF normalisation uses
    the low-frequency plateau, i.e. the omega -> 0 limit with V_s = -Q/C_f.
    """
    return -plant.static[1, 1] / ca.feedback_capacitance_f


def mode1_share_of_h0(plant):
    """Fraction of the static actuator -> sensor gain carried by mode 1 (rest: quasi-static)."""
    return plant.mode_static(0)[1, 1] / plant.static[1, 1]


def shear_strain(cfg, n_modes=3, reference_mode=3, points_per_element=5):
    """Core modal shear strain of modes 1..n without the piezos (patches replaced by foam).

    Parameters
    ----------
    cfg : config.BeamConfig
    n_modes : int
    reference_mode : int
        1-based mode used for the cross-mode normalisation, one of 1..n_modes.

    Returns
    -------
    dict
        'x_m' (p,), 'strain_per_sqrt_kg' (n, p) for mass-normalised modes,
        'normalised_per_mode' (n, p) (each mode divided by its max |S|),
        'normalised_to_reference' (n, p) (divided by max |S| of ``reference_mode``),
        'x_max_m' (n,) (x of max |S| per mode), 'frequencies_hz' (n,).
    """
    model = fe.build(cfg, patches=())
    check_n_modes(n_modes, model.n_dofs)
    check_n_modes(reference_mode, n_modes, 'reference_mode')
    md = modes(model)
    x, s = fe.core_shear_strain(model, md.shapes[:, :n_modes], points_per_element)
    peak = np.abs(s).max(axis=0)
    return {'x_m': x, 'strain_per_sqrt_kg': s.T, 'normalised_per_mode': (s / peak).T,
            'normalised_to_reference': (s / peak[reference_mode - 1]).T,
            'x_max_m': x[np.abs(s).argmax(axis=0)],
            'frequencies_hz': md.frequencies_hz[:n_modes]}
