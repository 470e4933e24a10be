"""Contact laws of the DEM as small Warp functions (SI units), one set per floating-point type.

Sign conventions: for a pair (i, j) the branch vector ``b`` points from the centre of i to the centre of j
(minimum image), ``n = b/|b|``; the overlap is ``delta = r_i + r_j - |b|`` (m) and the approach rate
``d(delta)/dt = (v_i - v_j)_c . n`` (m/s), with ``(v_i - v_j)_c`` the relative velocity of the two surfaces at
the contact point. The force on j is exactly minus the force on i (Newton's third law holds to the bit).
"""


import functools
from types import SimpleNamespace

from bedload.warp_runtime import init_warp

wp = init_warp()


@functools.cache
def contact_laws(real) -> SimpleNamespace:
    """The Warp functions of the contact law for the scalar type ``real`` (``wp.float64`` or ``wp.float32``)."""
    vec3 = wp.types.vector(3, real)

    @wp.func
    def minimum_image(d: vec3, lx: real, ly: real) -> vec3:
        """Minimum-image copy of the separation ``d`` (m) in a cell periodic in x (length ``lx``) and y
        (``ly``); the components of ``d`` must lie within (-lx, lx) and (-ly, ly)."""
        dx = d[0]
        dy = d[1]
        if dx > real(0.5) * lx:
            dx = dx - lx
        elif dx < -real(0.5) * lx:
            dx = dx + lx
        if dy > real(0.5) * ly:
            dy = dy - ly
        elif dy < -real(0.5) * ly:
            dy = dy + ly
        return vec3(dx, dy, d[2])

    @wp.func
    def normal_force(overlap: real, approach_rate: real, k_n: real, c_n: real) -> real:
        """Magnitude (N) of the repulsive normal force ``k_n delta + c_n d(delta)/dt``, never tensile.

        ``overlap`` (m), ``approach_rate`` (m/s), ``k_n`` (N/m), ``c_n`` (kg/s)."""
        return wp.max(k_n * overlap + c_n * approach_rate, real(0.0))

    @wp.func
    def normal_damping(m_eff: real, k_n: real, zeta: real) -> real:
        """Dashpot coefficient ``c_n = 2 zeta sqrt(m_eff k_n)`` (kg/s) for the effective mass ``m_eff`` (kg)."""
        return real(2.0) * zeta * wp.sqrt(m_eff * k_n)

    @wp.func
    def project_spring(spring: vec3, n: vec3) -> vec3:
        """Tangential spring elongation (m) projected onto the current tangent plane of normal ``n`` (the
        pair rotates by a tiny angle per step, so the length lost, of second order in it, is negligible)."""
        return spring - n * wp.dot(n, spring)

    @wp.func
    def tangential_force(elongation: vec3, n: vec3, k_t: real, limit: real):
        """Tangential force (N) on i and the updated spring elongation (m).

        ``elongation`` is the spring of the previous step advanced by the relative surface velocity at the
        contact times dt (m); its projection onto the tangent plane of normal ``n`` (which also drops the
        normal part of the velocity) is the new spring, turned into the force ``-k_t spring`` (k_t in N/m);
        beyond the Coulomb limit ``limit = mu_p F_n`` (N) the force is scaled back onto the limit and the
        spring shortened to match (sliding): both scaled by ``limit / |k_t spring|``. Whether a contact slides
        changes from step to step, so the scale is computed always and selected (no branch to mispredict
        late in the contact's chain of operations), with the square root and the division side by side."""
        s = project_spring(elongation, n)
        f2 = k_t * k_t * wp.dot(s, s)
        scale = wp.where(f2 > limit * limit, (limit / f2) * wp.sqrt(f2), real(1.0))
        s = s * scale
        return s * (-k_t), s

    @wp.func
    def pair_damping(inv_m_i: real, inv_m_j: real, k_n: real, zeta: real) -> real:
        """Dashpot coefficient c_n (kg/s) of the pair with inverse masses ``inv_m_i``, ``inv_m_j`` (1/kg, 0 for a
        fixed grain): :func:`normal_damping` of the effective mass ``1/(1/m_i + 1/m_j)``. A function of the pair
        alone, so the neighbour rebuild stores it with the pair."""
        return normal_damping(real(1.0) / (inv_m_i + inv_m_j), k_n, zeta)

    @wp.func
    def contact_response(
        b: vec3,
        dist2: real,
        r_i: real,
        r_j: real,
        v_i: vec3,
        v_j: vec3,
        w_i: vec3,
        w_j: vec3,
        spring: vec3,
        k_n: real,
        c_n: real,
        k_t: real,
        mu: real,
        dt: real,
    ):
        """Force on i (N), torques on i and on j (N m) from a touching pair, and the new spring elongation (m).

        ``b`` branch vector i -> j (m) with ``dist2 = |b|^2`` (m^2) below ``(r_i + r_j)^2``; radii (m);
        velocities (m/s); angular velocities (rad/s); ``c_n`` the pair's dashpot (kg/s, :func:`pair_damping`).
        The spring is advanced by the whole relative velocity and then projected (:func:`tangential_force`):
        ``project(spring + rel dt) = project(spring) + (rel - n (rel . n)) dt``, the tangential slip."""
        dist = wp.sqrt(dist2)
        n = b * (dist * (real(1.0) / dist2))  # 1/|b| with the square root and the division side by side
        overlap = (r_i + r_j) - dist
        arm_i = r_i - real(0.5) * overlap
        arm_j = r_j - real(0.5) * overlap
        # surface velocity of i minus that of j at the contact point: v_i + w_i x (arm_i n) - v_j - w_j x (-arm_j n)
        rel = (v_i - v_j) + wp.cross(w_i * arm_i + w_j * arm_j, n)
        f_n = normal_force(overlap, wp.dot(rel, n), k_n, c_n)
        f_t, s = tangential_force(spring + rel * dt, n, k_t, mu * f_n)
        lever = wp.cross(n, f_t)  # the torques about both centres: arm * (n x f_t)
        return f_t - n * f_n, lever * arm_i, lever * arm_j, s

    return SimpleNamespace(
        vec3=vec3,
        minimum_image=minimum_image,
        normal_force=normal_force,
        normal_damping=normal_damping,
        pair_damping=pair_damping,
        project_spring=project_spring,
        tangential_force=tangential_force,
        contact_response=contact_response,
    )
