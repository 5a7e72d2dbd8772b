"""Core segments along the beam: foam, spacers, piezo stacks and the air gap.

x = 0 is the clamp edge (the free length starts where the clamping blocks end; the clamped
part is taken as rigid and is not meshed), x = L the free tip. Spacer centres closer to the
clamp than half a spacer length would lie inside the clamping block and are rejected.
"""
import dataclasses
import math


@dataclasses.dataclass(frozen=True)
class Segment:
    """A core region [x0_m, x1_m] of one kind.

    ``kind`` is 'foam', 'spacer', 'gap' or a patch name ('actuator', 'sensor').
    """

    x0_m: float
    x1_m: float
    kind: str


def n_elements(mesh, length_m):
    """Elements of a core segment ``length_m`` long: ``mesh.elements_per_m`` times its length,
    rounded up, and at least ``mesh.min_elements_per_segment`` (inf when that overflows)."""
    n = length_m * mesh.elements_per_m
    return max(mesh.min_elements_per_segment, math.ceil(n) if math.isfinite(n) else n)


def patch_spans(cfg, patches=('actuator', 'sensor'), actuator_centre_m=None):
    """Spans [x0, x1] (m) of the piezo patches: the sensor follows the actuator after the gap.

    Parameters
    ----------
    cfg : BeamConfig
    patches : tuple of str
        Which patches are present.
    actuator_centre_m : float, optional
        Override of ``cfg.piezo.actuator_centre_m`` (for position sweeps).
    """
    p = cfg.piezo
    xc = p.actuator_centre_m if actuator_centre_m is None else actuator_centre_m
    a0 = xc - p.length_m / 2
    spans = {'actuator': (a0, a0 + p.length_m),
             'sensor': (a0 + p.length_m + p.gap_m, a0 + 2 * p.length_m + p.gap_m)}
    return {name: spans[name] for name in patches}


def spacer_spans(cfg):
    """Spans [x0, x1] (m) of the foam spacers."""
    half = cfg.spacers.length_m / 2
    return [(c - half, c + half) for c in cfg.spacers.centres_m]


def segments(cfg, patches=('actuator', 'sensor'), actuator_centre_m=None):
    """Ordered, gap-free list of core segments covering [0, L].

    The air gap between actuator and sensor exists only when both patches are present;
    a missing patch is replaced by foam.
    """
    spans = [(a, b, 'spacer') for a, b in spacer_spans(cfg)]
    pspans = patch_spans(cfg, patches, actuator_centre_m)
    spans += [(a, b, name) for name, (a, b) in pspans.items()]
    if len(pspans) == 2:
        spans.append((pspans['actuator'][1], pspans['sensor'][0], 'gap'))
    spans.sort()
    out, x = [], 0.0
    for a, b, kind in spans:
        if a < x - 1e-12 or b > cfg.length_m + 1e-12:
            raise ValueError(f'{cfg.source_name}: {kind} at [{a:g}, {b:g}] m overlaps another '
                             f'region or leaves the beam [0, {cfg.length_m:g}] m')
        if a > x + 1e-12:
            out.append(Segment(x, a, 'foam'))
        out.append(Segment(a, b, kind))
        x = b
    if x < cfg.length_m - 1e-12:
        out.append(Segment(x, cfg.length_m, 'foam'))
    return out
