"""Granular stress tensor per slice: kinetic (streaming) and contact (line-integral) parts.

Paper eq. (stressTensor) (Maurin et al. 2016, after Goldhirsch 2010 and Andreotti et al. 2013):

    sigma_ij = -(1/V) sum_p m_p v'_i v'_j  -  (1/V) sum_contacts f_i b_j

Conventions (the same as the paper's):

- ``sigma`` is the Cauchy stress, tension positive. Index i is the force (momentum) component and
  j the branch (plane normal) component, so ``sigma[..., i, j]`` with j = z is the i-traction on a
  horizontal plane exerted by the material above on the material below, and the x-momentum
  balance reads d(sigma_xz)/dz + rho_p phi g sin(a) + n<f_x> = 0 (paper eq. partXZch5).
- Per contact, ``force`` is the force ON particle j BY particle i and ``branch`` the vector FROM
  the centre of i TO the centre of j (minimum image). A repulsive (compressive) contact has force
  parallel to branch, so its contribution -f_i b_j has a negative diagonal: sigma_zz < 0 and the
  granular pressure P_p = -sigma_zz > 0. (Swapping i and j flips both vectors: f (x) b unchanged.)
- ``tau_p = sigma_xz = sigma[..., 0, 2]`` (x force on z planes). It is > 0 when the bed is sheared
  downstream (v_x increasing with z): the faster material above drags the material below
  downstream, e.g. on a lower-upper contact the lower grain's friction on the upper one points
  upstream (f_x < 0, b_z > 0) and -f_x b_z > 0; in the momentum balance
  tau_p(z) = g sin(a) int_z^h rho_p phi dz' > 0 (paper appendix, eq. mixtureXZ_INT).

Line integral (DESIGN "Stress tensor"; the 1D form of the Goldhirsch 2010 / Weinhart et al. 2012
coarse-graining with a slice weighting function): each contact's tensor -f (x) s, s the segment it
carries, is split among the slices the segment crosses in proportion to the length inside each,
which equals the z-extent inside the slice over |s_z|. This is exactly the momentum flux through
horizontal planes averaged over the slice, so sum_k sigma_k V_slice = -sum f (x) s for segments
inside the grid. A segment with s_z = 0 goes entirely to the slice containing it.

Fixed (bottom) particles: only the part of the branch from the mobile centre to the contact point
carries stress in the mobile material; the force the mobile particles exert on the fixed ones per
unit area is the basal traction t = sum f / (cell_x cell_y) [Pa], equal to sigma_{iz} at the bottom
(t_z = -P_p(0+) < 0 for a bed resting on the bottom, t_x = tau_p(0+) > 0 for a bed sheared
downstream).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .slices import SliceGrid, SlicedVolumes, sliced_volumes, solid_average

__all__ = [
    "ContactStress",
    "kinetic_stress",
    "contact_stress",
    "orient_fixed_contacts",
    "line_fractions",
    "pressure",
    "shear_stress",
]


def kinetic_stress(
    grid: SliceGrid,
    z,
    radii,
    masses,
    velocities,
    weights: SlicedVolumes | None = None,
) -> np.ndarray:
    """Kinetic (streaming) stress per slice, -(1/V) sum_p m_p v'_i v'_j [Pa], shape (n, 3, 3).

    z (N,) [m] centres, radii scalar or (N,) [m], masses scalar or (N,) [kg], velocities (N, 3)
    [m/s]. Particle p contributes to slice k with weight w_pk = V_pk / V_p (its sliced-volume
    fraction) and with the fluctuation v'_pk = v_p - <v>^s_k about the volume-weighted mean
    velocity of that slice (paper eq. stressTensor). ``weights`` may pass precomputed
    ``sliced_volumes(grid, z, radii)``.
    """
    w = sliced_volumes(grid, z, radii) if weights is None else weights
    v = np.asarray(velocities, dtype=float).reshape(-1, 3)
    m = np.broadcast_to(np.asarray(masses, dtype=float), (v.shape[0],))
    vmean = solid_average(w, v, fill_value=0.0)  # (n, 3)
    idx = w.slice_indices  # (N, k)
    mw = m[:, None] * w.fractions  # (N, k), zero outside the sphere's span
    vp = [v[:, c : c + 1] - vmean[idx, c] for c in range(3)]  # fluctuations, (N, k) each
    flat = idx.ravel()
    out = np.empty((grid.n, 3, 3))
    for a in range(3):
        for b in range(a, 3):
            s = np.bincount(flat, weights=(mw * vp[a] * vp[b]).ravel(), minlength=grid.n)
            out[:, a, b] = s
            out[:, b, a] = s
    return -out / grid.slice_volume


class ContactStress(NamedTuple):
    """Result of :func:`contact_stress`.

    sigma: (n, 3, 3) contact stress per slice [Pa]; basal_traction: (3,) force exerted by the mobile
    particles on the fixed ones per unit cell area [Pa] (sigma_{iz} at the bottom).
    """

    sigma: np.ndarray
    basal_traction: np.ndarray


def orient_fixed_contacts(z_i, branch, force, fixed_i, fixed_j):
    """Orient contacts so that particle i is mobile, for :func:`contact_stress`.

    Where i is fixed and j mobile the pair is swapped: z_i -> z_i + b_z, b -> -b, f -> -f (the force
    on the new j by the new i; f (x) b is unchanged). Contacts with both particles fixed carry no
    stress of the mobile material and are dropped. Returns (z_i, branch, force, fixed) where
    ``fixed`` flags contacts whose (new) j is fixed, plus ``keep`` the boolean mask of the kept
    input contacts (to select per-contact radii etc.).
    """
    z_i = np.asarray(z_i, dtype=float).ravel()
    b = np.asarray(branch, dtype=float).reshape(-1, 3)
    f = np.asarray(force, dtype=float).reshape(-1, 3)
    fi = np.asarray(fixed_i, dtype=bool).ravel()
    fj = np.asarray(fixed_j, dtype=bool).ravel()
    keep = ~(fi & fj)
    swap = fi & ~fj
    z_new = np.where(swap, z_i + b[:, 2], z_i)
    sgn = np.where(swap, -1.0, 1.0)[:, None]
    return z_new[keep], (sgn * b)[keep], (sgn * f)[keep], (fi ^ fj)[keep], keep


def line_fractions(grid: SliceGrid, z_start, seg_z):
    """Iterate over the slices crossed by vertical extents [z_start, z_start + seg_z].

    Yields (contact indices, slice indices, fraction of the segment's z-extent in that slice), one
    tuple per offset from each segment's lowest slice inside the grid (so the Python loop runs over
    at most the largest span, a few tens of slices, never over contacts). Fractions over the whole
    grid sum to (inside extent)/(total extent); a zero-extent segment gets fraction 1 in the slice
    containing it (if inside the grid).
    """
    z_start = np.asarray(z_start, dtype=float)
    seg_z = np.asarray(seg_z, dtype=float)
    za = np.minimum(z_start, z_start + seg_z)
    zb = np.maximum(z_start, z_start + seg_z)
    length = zb - za
    n = grid.n
    lo = grid.slice_index(za)
    hi = grid.slice_index(zb)
    lo = np.where(grid.z0 + lo * grid.dz > za, lo - 1, lo)
    hi = np.where(grid.z0 + (hi + 1) * grid.dz <= zb, hi + 1, hi)
    point = length == 0.0
    hi = np.where(point, lo, hi)
    inside = (hi >= 0) & (lo < n)
    first = np.clip(lo, 0, n - 1)
    span = np.where(inside, np.clip(hi, 0, n - 1) - first + 1, 0)
    sel = np.nonzero(span > 0)[0]
    first, span, za, zb, length, point = first[sel], span[sel], za[sel], zb[sel], length[sel], point[sel]
    safe_len = np.where(point, 1.0, length)
    for o in range(int(span.max()) if span.size else 0):
        act = np.nonzero(span > o)[0]
        k = first[act] + o
        lo_edge = grid.z0 + k * grid.dz
        hi_edge = grid.z0 + (k + 1) * grid.dz
        ext = np.minimum(zb[act], hi_edge) - np.maximum(za[act], lo_edge)
        frac = np.where(point[act], 1.0, np.maximum(ext, 0.0) / safe_len[act])
        yield sel[act], k, frac


def contact_stress(
    grid: SliceGrid,
    z_i,
    branch,
    force,
    *,
    fixed=None,
    contact_offset=None,
    radius_i=None,
    radius_j=None,
) -> ContactStress:
    """Contact stress per slice, -(1/V) sum_c f_i s_j split along each branch (exact line integral).

    Per contact c (M contacts, vectorised):

    - z_i (M,) [m]: height of the centre of particle i (always a mobile particle; see
      :func:`orient_fixed_contacts`);
    - branch (M, 3) [m]: vector from the centre of i to the centre of j, minimum image;
    - force (M, 3) [N]: force on j by i (repulsive contact: parallel to branch);
    - fixed (M,) bool, optional: j is a fixed (bottom) particle. For those the stress-carrying
      segment s runs from the centre of i to the contact point only, and f is summed into the basal
      traction. The segment is ``contact_offset`` (M, 3) (vector from centre i to the contact point)
      if given, else b * (R_i - delta/2)/|b| with the overlap delta = R_i + R_j - |b| (contact point
      in the middle of the overlap, as in YADE's ScGeom), from ``radius_i``, ``radius_j`` (scalars or
      (M,)). For mobile-mobile contacts s = b.

    Returns :class:`ContactStress` (sigma (n, 3, 3) [Pa], basal_traction (3,) [Pa]). Segments
    partly outside the grid contribute only the part inside.
    """
    z_i = np.asarray(z_i, dtype=float).ravel()
    b = np.asarray(branch, dtype=float).reshape(-1, 3)
    f = np.asarray(force, dtype=float).reshape(-1, 3)
    m = z_i.shape[0]
    if b.shape[0] != m or f.shape[0] != m:
        raise ValueError(f"contact_stress: z_i, branch and force must have the same length ({m}, {b.shape[0]}, {f.shape[0]})")
    seg = b
    basal = np.zeros(3)
    if fixed is not None:
        fx = np.broadcast_to(np.asarray(fixed, dtype=bool), (m,))
        if fx.any():
            if contact_offset is not None:
                off = np.asarray(contact_offset, dtype=float).reshape(-1, 3)
                if off.shape[0] != m:
                    off = np.broadcast_to(off, (m, 3))
            else:
                if radius_i is None or radius_j is None:
                    raise ValueError("contact_stress: fixed contacts need contact_offset or radius_i and radius_j")
                ri = np.broadcast_to(np.asarray(radius_i, dtype=float), (m,))
                rj = np.broadcast_to(np.asarray(radius_j, dtype=float), (m,))
                dist = np.linalg.norm(b, axis=1)
                delta = ri + rj - dist
                with np.errstate(invalid="ignore", divide="ignore"):
                    s = np.where(dist > 0, (ri - 0.5 * delta) / dist, 0.0)
                off = b * s[:, None]
            seg = np.where(fx[:, None], off, b)
            basal = f[fx].sum(axis=0) / grid.area
    tens = -(f[:, :, None] * seg[:, None, :]).reshape(m, 9)  # -f_i s_j
    out = np.zeros((grid.n, 9))
    for c_idx, k, frac in line_fractions(grid, z_i, seg[:, 2]):
        t = tens[c_idx]
        for comp in range(9):
            out[:, comp] += np.bincount(k, weights=frac * t[:, comp], minlength=grid.n)
    return ContactStress(sigma=out.reshape(grid.n, 3, 3) / grid.slice_volume, basal_traction=basal)


def pressure(sigma) -> np.ndarray:
    """Granular pressure P_p = -sigma_zz [Pa] (> 0 in compression)."""
    return -np.asarray(sigma)[..., 2, 2]


def shear_stress(sigma) -> np.ndarray:
    """Granular shear stress tau_p = sigma_xz = sigma[..., 0, 2] [Pa] (> 0 when sheared downstream).

    Index 0 is the force (x) component, 2 the branch/plane-normal (z) component: the x-traction on
    a horizontal plane, the component whose z-derivative enters the x-momentum balance.
    """
    return np.asarray(sigma)[..., 0, 2]
