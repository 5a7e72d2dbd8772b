"""Layerwise 1-D finite elements of the sandwich beam with embedded shear piezos.

Kinematics
----------
Each facing is an Euler-Bernoulli beam with its own axial displacement (u_t top, u_b bottom,
at the facing centroids) and both share one deflection W(x). Sharing W is justified because
the core (0.5 mm) is thin and its through-thickness (peel) stiffness is orders of magnitude
above the bending stiffness of the facings over the wavelengths of interest, so the facings
do not separate; the core is taken to carry transverse shear only (no axial stress). The
axial displacements at the core surfaces (the inner facing surfaces, half a facing thickness
from the centroids) are U_h = u_t + (t_f/2) W' and U_l = u_b - (t_f/2) W', so the core slip
and shear strain are

    Delta = U_h - U_l + h W' = u_t - u_b + (h + t_f) W',   S = Delta / h
          = U_d/(h/2) + W'  with U_d = (U_h - U_l)/2.

Elements: quadratic Lagrange interpolation for u_t, u_b (end nodes plus one mid node) and
cubic Hermite for W, so that Delta is quadratic from both contributions (consistent
interpolation: no shear locking as the core shear stiffness grows). Facing mass includes axial
inertia (which gives the composite rotary inertia); the core mass acts on W only.

Piezo stack (per unit area): the piezo in series with ``layers`` alumina and glue layers,
all carrying the same shear stress tau. With slip Delta over the stack and compliance
c = t_p s55 + sum t_k / G_k (m^3/N), the 1-D law of RIG.md gives
    tau = Delta/c - (d15/c) V,   D = (d15/c) Delta + (eps^T/t_p - d15^2/c) V,
i.e. an electric enthalpy  H = 1/2 q^T K q - V theta^T q - 1/2 C_p V^2. One voltage DOF per
patch (equipotential electrodes). The stack layers' extra thickness is not added to the
geometry (the built sample recesses the stack), only their compliance and mass.

Global DOF numbering: node k (at element ends) has [u_t, u_b, W, W'] at 6k..6k+3, the mid node
of element e has [u_t, u_b] at 6e+4, 6e+5. The clamp (x = 0) removes the four DOFs of node 0.
"""
import dataclasses

import numpy as np

from .layout import n_elements, patch_spans, segments

_GAUSS_POINTS, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(4)  # exact for Hermite mass
_GAUSS_XI, _GAUSS_W = (_GAUSS_POINTS + 1) / 2, _GAUSS_WEIGHTS / 2     # mapped to [0, 1]
N_CLAMPED = 4


@dataclasses.dataclass(frozen=True)
class Patch:
    """A piezo patch: coupling vector theta (N/V = C/m, shape (n,)), clamped capacitance C_p
    (F) and span (m). Charge out of the electrode: Q = theta^T q + C_p V."""

    theta: np.ndarray
    capacitance_f: float
    span_m: tuple


@dataclasses.dataclass(frozen=True)
class FEModel:
    """Assembled model on the free (unclamped) DOFs.

    Attributes
    ----------
    K, M : ndarray, shape (n, n)
        Short-circuit stiffness (N/m) and mass (kg) matrices.
    patches : dict of str to Patch
    base_inertia_kg : ndarray, shape (n,)
        (M r) on the free DOFs, r the rigid unit translation of all nodes including the
        clamped one; a base acceleration z1'' loads the relative motion with -(M r) z1''.
    total_mass_kg : float
        r^T M r, the mass of the free length.
    tip_index : int
        Index of the tip deflection W(L).
    x_nodes_m : ndarray, shape (ne + 1,)
        Element end-node positions.
    core_thickness_m, facing_offset_m : float
        h and d = h + t_f (distance between facing centroids).
    """

    K: np.ndarray
    M: np.ndarray
    patches: dict
    base_inertia_kg: np.ndarray
    total_mass_kg: float
    tip_index: int
    x_nodes_m: np.ndarray
    core_thickness_m: float
    facing_offset_m: float

    @property
    def n_dofs(self):
        return self.K.shape[0]

    def w_indices(self):
        """Free-DOF indices of the deflection W at nodes 1..ne (node 0 is clamped)."""
        return 6 * np.arange(1, len(self.x_nodes_m)) + 2 - N_CLAMPED


def shape_functions(xi, le, d):
    """Shape-function rows of one element at local coordinates xi in [0, 1].

    Parameters
    ----------
    xi : ndarray, shape (g,)
    le : float
        Element length (m).
    d : float
        Distance between facing centroids (m).

    Returns
    -------
    dict of str to ndarray, shape (g, 10)
        'ut', 'ub', 'dut', 'dub' (axial, and d/dx), 'w', 'dw', 'ddw' (deflection and its
        x-derivatives) and 'slip' (core slip Delta = u_t - u_b + d W').
    """
    xi = np.asarray(xi, dtype=float)
    z = np.zeros((xi.size, 10))
    lag = np.stack([2 * (xi - 0.5) * (xi - 1), 4 * xi * (1 - xi), 2 * xi * (xi - 0.5)], 1)
    dlag = np.stack([4 * xi - 3, 4 - 8 * xi, 4 * xi - 1], 1) / le
    her = np.stack([1 - 3 * xi**2 + 2 * xi**3, le * (xi - 2 * xi**2 + xi**3),
                    3 * xi**2 - 2 * xi**3, le * (xi**3 - xi**2)], 1)
    dher = np.stack([-6 * xi + 6 * xi**2, le * (1 - 4 * xi + 3 * xi**2),
                     6 * xi - 6 * xi**2, le * (3 * xi**2 - 2 * xi)], 1) / le
    ddher = np.stack([-6 + 12 * xi, le * (-4 + 6 * xi), 6 - 12 * xi, le * (6 * xi - 2)],
                     1) / le**2
    out = {k: z.copy() for k in ('ut', 'ub', 'dut', 'dub', 'w', 'dw', 'ddw')}
    for key, vals in (('ut', lag), ('dut', dlag)):
        out[key][:, [0, 4, 6]] = vals
    for key, vals in (('ub', lag), ('dub', dlag)):
        out[key][:, [1, 5, 7]] = vals
    for key, vals in (('w', her), ('dw', dher), ('ddw', ddher)):
        out[key][:, [2, 3, 8, 9]] = vals
    out['slip'] = out['ut'] - out['ub'] + d * out['dw']
    return out


def _gram(rows, le):
    """Integral over the element of rows^T rows (Gauss quadrature), shape (10, 10)."""
    return le * np.einsum('g,gi,gj->ij', _GAUSS_W, rows, rows)


def _element(le, d, props):
    """Element stiffness and mass (10x10) and slip integral (10,) for constant properties."""
    f = shape_functions(_GAUSS_XI, le, d)
    ke = (props['ea'] * (_gram(f['dut'], le) + _gram(f['dub'], le))
          + 2 * props['ei'] * _gram(f['ddw'], le) + props['ks'] * _gram(f['slip'], le))
    me = (props['rho_a'] * (_gram(f['ut'], le) + _gram(f['ub'], le))
          + (2 * props['rho_a'] + props['core_mass']) * _gram(f['w'], le))
    slip = le * _GAUSS_W @ f['slip']
    return ke, me, slip


def _stack_compliance(cfg, glue_factor):
    """Shear compliance of a piezo stack per unit area, c (m^3/N)."""
    st = cfg.stack
    c = cfg.piezo.thickness_m * cfg.piezo.compliance_s55_m2_per_n
    c += st.alumina.layers * st.alumina.thickness_m / st.alumina.shear_modulus_pa
    c += st.glue.layers * st.glue.thickness_m / (glue_factor * st.glue.shear_modulus_pa)
    return c


def _segment_props(cfg, kind):
    """Core shear stiffness k_s (N/m^2), core mass (kg/m), coupling e (N/(V m)), C_p/l (F/m)."""
    h, b = cfg.core_thickness_m, cfg.width_m
    if kind == 'gap':
        return 0.0, 0.0, 0.0, 0.0
    if kind in ('foam', 'spacer'):
        mat = cfg.foam if kind == 'foam' else cfg.spacers.material
        return mat.shear_modulus_pa * b / h, mat.density_kg_m3 * b * h, 0.0, 0.0
    p, st = cfg.piezo, cfg.stack
    factor = getattr(st, f'{kind}_glue_stiffness_factor')
    c = _stack_compliance(cfg, factor)
    mass = p.width_m * (p.density_kg_m3 * p.thickness_m
                        + sum(L.layers * L.density_kg_m3 * L.thickness_m
                              for L in (st.alumina, st.glue)))
    cap = p.width_m * (p.permittivity_f_per_m / p.thickness_m - p.d15_m_per_v**2 / c)
    return p.width_m / c, mass, p.width_m * p.d15_m_per_v / c, cap


def mesh(cfg, patches=('actuator', 'sensor'), actuator_centre_m=None):
    """Element end positions (m) and per-element segment kinds, aligned with segment edges."""
    x, kinds = [0.0], []
    for seg in segments(cfg, patches, actuator_centre_m):
        length = seg.x1_m - seg.x0_m
        n = n_elements(cfg.mesh, length)
        x.extend(np.linspace(seg.x0_m, seg.x1_m, n + 1)[1:])
        kinds.extend([seg.kind] * n)
    return np.array(x), kinds


def build(cfg, patches=('actuator', 'sensor'), actuator_centre_m=None):
    """Assemble the clamped-free sandwich model.

    Parameters
    ----------
    cfg : BeamConfig
    patches : tuple of str
        Piezo patches present ('actuator', 'sensor'); absent ones are replaced by foam.
    actuator_centre_m : float, optional
        Actuator centre x (m), overriding the config (the sensor follows after the gap).

    Returns
    -------
    FEModel
    """
    x, kinds = mesh(cfg, patches, actuator_centre_m)
    fc = cfg.facing
    b, t = cfg.width_m, fc.thickness_m
    d = cfg.core_thickness_m + t
    ne = len(kinds)
    n = 6 * ne + 4
    K, M = np.zeros((n, n)), np.zeros((n, n))
    theta = {name: np.zeros(n) for name in patches}
    caps = dict.fromkeys(patches, 0.0)
    base = dict(ea=fc.youngs_modulus_pa * b * t, ei=fc.youngs_modulus_pa * b * t**3 / 12,
                rho_a=fc.density_kg_m3 * b * t)
    for e, kind in enumerate(kinds):
        le = x[e + 1] - x[e]
        ks, core_mass, coupling, cap_per_m = _segment_props(cfg, kind)
        ke, me, slip = _element(le, d, dict(base, ks=ks, core_mass=core_mass))
        block = slice(6 * e, 6 * e + 10)
        K[block, block] += ke
        M[block, block] += me
        if kind in theta:
            theta[kind][block] += coupling * slip
            caps[kind] += cap_per_m * le
    free = slice(N_CLAMPED, None)
    spans = patch_spans(cfg, patches, actuator_centre_m)
    pats = {k: Patch(theta[k][free].copy(), caps[k], spans[k]) for k in patches}
    rigid = np.zeros(n)
    rigid[2::6] = 1.0
    return FEModel(K=K[free, free].copy(), M=M[free, free].copy(), patches=pats,
                   base_inertia_kg=(M @ rigid)[free], total_mass_kg=float(rigid @ M @ rigid),
                   tip_index=6 * ne + 2 - N_CLAMPED,
                   x_nodes_m=x, core_thickness_m=cfg.core_thickness_m, facing_offset_m=d)


def core_shear_strain(model, q, points_per_element=5):
    """Core shear strain S(x) = Delta/h of a displacement vector.

    Parameters
    ----------
    model : FEModel
    q : ndarray, shape (n,) or (n, k)
        Displacements on the free DOFs (k vectors, e.g. mode shapes).
    points_per_element : int

    Returns
    -------
    x_m : ndarray, shape (p,)
    strain : ndarray, shape (p,) or (p, k)
        Dimensionless shear strain per unit of q (per sqrt(kg) for mass-normalised modes).
    """
    q = np.asarray(q)
    full = np.concatenate([np.zeros((N_CLAMPED,) + q.shape[1:]), q])
    xi = np.linspace(0.0, 1.0, points_per_element)
    xs, vals = [], []
    for e in range(len(model.x_nodes_m) - 1):
        le = model.x_nodes_m[e + 1] - model.x_nodes_m[e]
        rows = shape_functions(xi, le, model.facing_offset_m)['slip']
        xs.append(model.x_nodes_m[e] + xi * le)
        vals.append(rows @ full[6 * e:6 * e + 10])
    return np.concatenate(xs), np.concatenate(vals) / model.core_thickness_m
