"""Particle -> profile averaging used by the coupling (slices of the case, exact sliced volumes) and the
conservative transfer between the averaging slices and the fluid nodes."""

from __future__ import annotations

import numpy as np
from scipy import sparse

from bedload.coarse import SliceGrid, sliced_volumes, solid_average, volume_fraction


def slice_fluid_overlap(grid: SliceGrid, z_nodes: np.ndarray) -> sparse.csr_matrix:
    """Overlap lengths (m) between the fluid control volumes and the slices, shape (n_nodes, n_slices).

    The control volume of node j is [z_{j-1/2}, z_{j+1/2}] (node n: up to h); the no-slip node 0 has none and
    the interval [0, z_{1/2}] is lumped into node 1, so that integrals are transferred exactly.
    """
    faces = 0.5 * (z_nodes[1:] + z_nodes[:-1])
    low = np.concatenate(([z_nodes[0]], [z_nodes[0]], faces[1:]))
    high = np.concatenate(([z_nodes[0]], faces[1:], [z_nodes[-1]]))
    edges = grid.edges
    rows, cols, vals = [], [], []
    for j in range(1, z_nodes.size):
        k0 = max(int(np.floor((low[j] - grid.z0) / grid.dz)), 0)
        k1 = min(int(np.ceil((high[j] - grid.z0) / grid.dz)), grid.n)
        for k in range(k0, k1):
            overlap = min(high[j], edges[k + 1]) - max(low[j], edges[k])
            if overlap > 0:
                rows.append(j)
                cols.append(k)
                vals.append(overlap)
    return sparse.csr_matrix((vals, (rows, cols)), shape=(z_nodes.size, grid.n))


class ProfileTransfer:
    """Moves slice profiles onto the fluid nodes: densities conservatively, volume fractions as averages."""

    def __init__(self, grid: SliceGrid, z_nodes: np.ndarray):
        self.grid = grid
        self.overlap = slice_fluid_overlap(grid, z_nodes)
        self.lengths = np.asarray(self.overlap.sum(axis=1)).ravel()
        self.widths = control_widths(z_nodes)

    def density(self, slice_values: np.ndarray) -> np.ndarray:
        """Nodal values f_j with sum_j f_j w_j = sum_k f_k dz (w_j the node's control width)."""
        out = np.zeros(self.widths.size)
        integral = self.overlap @ slice_values
        out[1:] = integral[1:] / self.widths[1:]
        out[0] = out[1]
        return out

    def average(self, slice_values: np.ndarray) -> np.ndarray:
        """Length-weighted mean of the slices covering each node's interval (node 0 takes node 1's)."""
        out = np.zeros(self.widths.size)
        integral = self.overlap @ slice_values
        out[1:] = integral[1:] / self.lengths[1:]
        out[0] = out[1]
        return out


def control_widths(z_nodes: np.ndarray) -> np.ndarray:
    """Control-volume width of each fluid node (m): [z_{j-1/2}, z_{j+1/2}], node n up to h; 0 for node 0."""
    widths = np.diff(np.concatenate(([0.0], 0.5 * (z_nodes[1:] + z_nodes[:-1]), [z_nodes[-1]])))
    widths[0] = 0.0
    return widths


def lump_into_fluid(node_sums: np.ndarray, z_nodes: np.ndarray, area: float) -> np.ndarray:
    """Nodal densities f_j = S_j / (A w_j) of per-node sums S_j (the no-slip node 0 has no control volume:
    its share goes to node 1), so that sum_j f_j w_j A = sum_j S_j exactly. Units: those of S per m^3."""
    sums = np.asarray(node_sums, dtype=float).copy()
    sums[1] += sums[0]
    out = np.zeros_like(sums)
    out[1:] = sums[1:] / (area * control_widths(z_nodes)[1:])
    out[0] = out[1]
    return out


def hat_density(z_nodes: np.ndarray, z, values, area: float) -> np.ndarray:
    """Nodal density of per-grain ``values`` spread with the hat functions of the uniform fluid nodes at the
    grain centres ``z`` (m): the host twin of the reaction accumulated by the fluid-force kernel. Grains
    outside [0, h] go to the end nodes, as the kernel's clamped interpolation samples them there."""
    z_nodes = np.asarray(z_nodes, dtype=float)
    dz = z_nodes[1] - z_nodes[0]
    s = np.clip(np.asarray(z, dtype=float) / dz, 0.0, z_nodes.size - 1)
    j = np.minimum(s.astype(np.int64), z_nodes.size - 2)
    t = s - j
    v = np.asarray(values, dtype=float)
    sums = np.bincount(j, (1.0 - t) * v, minlength=z_nodes.size) + np.bincount(j + 1, t * v, minlength=z_nodes.size)
    return lump_into_fluid(sums, z_nodes, area)


def particle_profiles(grid: SliceGrid, z, radii, velocities):
    """phi and <v>^s (3 components) on the slices.

    Returns (weights, dict) where weights are the exact sliced volumes (reused by the stress sampling).
    """
    weights = sliced_volumes(grid, z, radii)
    return weights, {"phi": volume_fraction(weights), "v": solid_average(weights, velocities, fill_value=0.0)}


def load_above(grid: SliceGrid, z, forces) -> np.ndarray:
    """Slice averages of the external force per unit area on the grains whose centres lie above each plane.

    L(z) = (1/A) sum_{p: z_p > z} f_p, averaged over each slice (a grain inside slice k counts with the
    fraction (z_p - z_k)/dz of the slice lying below its centre). This places each grain's load at its
    centre, as the line-integral contact stress does, so in a steady state the particle-phase balance
    sigma_xz(z) = L_x(z), -sigma_zz(z) = -L_z(z) holds slice by slice up to statistical noise, whereas the
    paper's volume-weighted weight above differs from it by up to ~0.1 d of grains where phi changes within a
    diameter (the bed surface, the layered bottom). Grains above the grid load every slice, grains below it
    none. forces (N, 3) in N; returns (n, 3) in Pa.
    """
    position = (np.asarray(z, dtype=float) - grid.z0) / grid.dz
    f = np.asarray(forces, dtype=float).reshape(-1, 3)
    k = np.floor(position).astype(np.int64)
    inside = (k >= 0) & (k < grid.n)
    ki, fraction = k[inside], (position - k)[inside]
    out = np.empty((grid.n, 3))
    for c in range(3):
        whole = np.bincount(ki, weights=f[inside, c], minlength=grid.n)
        part = np.bincount(ki, weights=f[inside, c] * fraction, minlength=grid.n)
        higher = np.concatenate((np.cumsum(whole[::-1])[::-1][1:], [0.0]))
        out[:, c] = higher + part + f[k >= grid.n, c].sum()
    return out / grid.area
