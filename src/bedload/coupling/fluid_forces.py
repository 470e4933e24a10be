"""Fluid forces on the particles: hindered drag and wall-normal buoyancy (paper eqs. drag, generalisedBuoyancy).

At every DEM step each grain p gets
    F_D = 1/2 rho_f (pi d^2/4) C_D |u_f - v| (u_f - v),   C_D |w| = (a |w| + b nu_f/d) (1 - phi)^(-n)
    F_b = rho_f V_p g cos(a) e_z
with the fluid velocity u_f = (u(z_p), 0, 0) and phi(z_p) interpolated linearly from the fluid nodes at the
particle centre. The kernel also accumulates, per grain, the streamwise drag and the linear drag coefficient
k_p = 1/2 rho_f (pi d^2/4) C_D|w| over the fluid period, so that the fluid receives the drag density the
grains actually felt (time-averaged, exactly conservative).

The drag law here is the Warp twin of :func:`bedload.laws.drag.drag_force`; tests/test_coupling.py checks that
the two agree to round-off.
"""

from __future__ import annotations

import functools
from types import SimpleNamespace

from bedload.warp_runtime import init_warp

wp = init_warp()


@functools.cache
def fluid_force_kernels(real) -> SimpleNamespace:
    """Kernels for the scalar type ``real`` (``wp.float64`` or ``wp.float32``)."""
    vec3 = wp.types.vector(3, real)

    @wp.func
    def profile_at(values: wp.array(dtype=real), z: real, dz: real, n_nodes: int) -> real:
        """Linear interpolation of nodal values (uniform spacing dz, node 0 at z = 0), clamped at the ends."""
        s = wp.clamp(z / dz, real(0.0), real(n_nodes - 1))
        j = wp.min(int(s), n_nodes - 2)
        t = s - real(j)
        return values[j] * (real(1.0) - t) + values[j + 1] * t

    @wp.func
    def drag_coefficient_times_speed(speed: real, phi: real, d: real, nu_f: real, a: real, b: real, n: real) -> real:
        """C_D |w| = (a |w| + b nu_f / d)(1 - phi)^(-n) (m/s)."""
        return (a * speed + b * nu_f / d) * wp.pow(real(1.0) - phi, -n)

    @wp.kernel
    def fluid_force(
        positions: wp.array(dtype=vec3),
        velocities: wp.array(dtype=vec3),
        fluid_u: wp.array(dtype=real),
        fluid_phi: wp.array(dtype=real),
        dz: real,
        n_nodes: int,
        rho_f: real,
        nu_f: real,
        d: real,
        drag_a: real,
        drag_b: real,
        drag_n: real,
        buoyancy: real,
        external_force: wp.array(dtype=vec3),
        drag_x_sum: wp.array(dtype=real),
        drag_coefficient_sum: wp.array(dtype=real),
    ):
        p = wp.tid()
        z = positions[p][2]
        u = profile_at(fluid_u, z, dz, n_nodes)
        phi = profile_at(fluid_phi, z, dz, n_nodes)  # already capped at PHI_CAP on the host
        w = vec3(u, real(0.0), real(0.0)) - velocities[p]
        area = real(0.25) * real(3.141592653589793) * d * d
        k = real(0.5) * rho_f * area * drag_coefficient_times_speed(wp.length(w), phi, d, nu_f, drag_a, drag_b, drag_n)
        drag = k * w
        external_force[p] = external_force[p] + drag + vec3(real(0.0), real(0.0), buoyancy)
        drag_x_sum[p] = drag_x_sum[p] + drag[0]
        drag_coefficient_sum[p] = drag_coefficient_sum[p] + k

    return SimpleNamespace(vec3=vec3, fluid_force=fluid_force, profile_at=profile_at)


# Both precisions are built at import so the Warp module (and its cached binary) is the same in every process.
FLUID_FORCE_KERNELS = {"float64": fluid_force_kernels(wp.float64), "float32": fluid_force_kernels(wp.float32)}
