"""Warp kernels of one DEM step, thin wrappers around the laws in :mod:`bedload.dem.laws`.

One step is the rebuild (``clear_cells``, ``link_cells``, ``gather_candidates``, the row offsets
``block_totals``, ``block_starts``, ``row_starts``, then ``fill_rows``, ``commit_rows`` and ``close_rebuild``,
launched under a conditional on the rebuild flag: a CUDA conditional node, a recorded branch on the CPU),
``contact_forces`` and ``integrate`` (which raises the rebuild flag when a grain has moved more than half
its own drift allowance since the last build). Force hooks run between the last two.

Each grain gets, at every build, a drift allowance a_i: half the skin for a grain at rest, more for a grain
that moves, so that it lasts ``skin_horizon`` steps at the speed it has (between half the skin and half
``max_skin``). Neighbour rows hold, for each mobile grain i, the grains j within ``r_i + r_j + a_i + a_j`` that
are either
mobile with ``j < i`` or fixed, sorted by index, with the tangential spring and the dashpot coefficient of
each pair (the dashpot depends on the two masses only, so the rebuild stores it): every pair is held once,
computed once, and its force added to i and subtracted from j (the partners of a row with lower
indices are those a pass in index order has just read, still in the cache: on the 1e5 bench bed
150-165 ns per grain-step against 180-200 with the opposite rule, docs/verification.md) (plain adds on the CPU, where a launch runs
serially, so trajectories there are bit-reproducible; atomics on CUDA). Rows of fixed grains are empty.
The rows are compact (CSR): row i holds slots ``start[i]`` to ``start[i] + count[i] - 1`` of flat pair
arrays, the offsets an exclusive scan of the counts at each build, so that a step streams only the pairs
that exist (padded rows of ``max_neighbors`` slots made a bed of 1e5 grains three times slower per grain
than one of 1e3, docs/verification.md). A build writes the new rows beside the old ones, carrying each kept
pair's spring over by a merge of the two sorted rows, and then moves them in.
The rows are complete while every grain stays within its own allowance of where it was at the build (then
no pair left out can have closed the margin a_i + a_j), which ``integrate`` checks. With a uniform allowance
(``max_skin = skin``) this is the classical Verlet rule of half the skin.
Cells are linked lists (``heads`` per cell for the mobile grains, ``heads[n_cells + cell]`` for the fixed
ones, ``next`` per grain), periodic in x and y, clamped in z, at least ``2 r_max + max_skin`` wide.
"""


import functools
from types import SimpleNamespace

from bedload.dem.laws import contact_laws
from bedload.warp_runtime import init_warp

wp = init_warp()
wp.set_module_options({"enable_backward": False})


@functools.cache
def dem_kernels(real) -> SimpleNamespace:
    """The DEM kernels for the scalar type ``real`` (``wp.float64`` or ``wp.float32``)."""
    laws = contact_laws(real)
    vec3 = laws.vec3
    minimum_image = laws.minimum_image
    contact_response = laws.contact_response
    pair_damping = laws.pair_damping

    @wp.func
    def wrap_index(c: int, n: int) -> int:
        """``c`` modulo ``n`` in [0, n)."""
        m = c % n
        if m < 0:
            m = m + n
        return m

    @wp.func
    def cell_of(p: vec3, inv_w: vec3, z0: real, dims: wp.vec3i) -> wp.vec3i:
        """Integer cell coordinates of the point ``p`` (m): periodic in x and y, clamped in z."""
        cx = wrap_index(int(wp.floor(p[0] * inv_w[0])), dims[0])
        cy = wrap_index(int(wp.floor(p[1] * inv_w[1])), dims[1])
        cz = wp.clamp(int(wp.floor((p[2] - z0) * inv_w[2])), 0, dims[2] - 1)
        return wp.vec3i(cx, cy, cz)

    @wp.func
    def drift_allowance(speed: real, horizon: real, least: real, most: real) -> real:
        """How far (m) a grain moving at ``speed`` (m/s) may drift before its rows are rebuilt: the distance it
        covers in ``horizon`` (s), between ``least`` and ``most`` (half the skin and half the largest skin)."""
        return wp.clamp(speed * horizon, least, most)

    @wp.func
    def sort_row(nb_tmp: wp.array(dtype=wp.int32), row: int, count: int):
        """Sort the ``count`` entries of ``nb_tmp`` from ``row`` on ascending (insertion sort: rows are short)."""
        for k in range(row + 1, row + count):
            j = nb_tmp[k]
            m = int(k)
            while m > row:
                if nb_tmp[m - 1] < j:
                    break
                nb_tmp[m] = nb_tmp[m - 1]
                m = m - 1
            nb_tmp[m] = j

    @wp.kernel
    def clear_cells(heads: wp.array(dtype=wp.int32)):
        """Empty the linked lists of every cell, mobile and fixed (first kernel of a rebuild)."""
        heads[wp.tid()] = -1

    @wp.kernel
    def close_rebuild(flag: wp.array(dtype=wp.int32), rebuilds: wp.array(dtype=wp.int64)):
        """Count the rebuild just done and lower the flag (last kernel of a rebuild, one thread)."""
        if flag[0] != 0:
            rebuilds[0] = rebuilds[0] + wp.int64(1)
        flag[0] = 0

    @wp.kernel
    def link_cells(
        x: wp.array(dtype=vec3),
        v: wp.array(dtype=vec3),
        fixed: wp.array(dtype=wp.int32),
        flag: wp.array(dtype=wp.int32),
        inv_w: vec3,
        z0: real,
        dims: wp.vec3i,
        horizon: real,
        least: real,
        most: real,
        allowance: wp.array(dtype=real),
        heads: wp.array(dtype=wp.int32),
        next_in_cell: wp.array(dtype=wp.int32),
    ):
        """Give every grain its drift allowance and push it onto the linked list of its cell (only when a
        rebuild is due): mobile grains onto ``heads[c]``, fixed ones onto ``heads[n_cells + c]``. A serial
        launch (the CPU) pushes in decreasing index, so each list then runs in increasing index."""
        if flag[0] == 0:
            return
        i = x.shape[0] - 1 - wp.tid()
        allowance[i] = drift_allowance(wp.length(v[i]), horizon, least, most)
        c = cell_of(x[i], inv_w, z0, dims)
        n_cells = dims[0] * dims[1] * dims[2]
        slot = (c[2] * dims[1] + c[1]) * dims[0] + c[0] + wp.where(fixed[i] != 0, n_cells, 0)
        next_in_cell[i] = wp.atomic_exch(heads, slot, i)

    @wp.kernel
    def gather_candidates(
        x: wp.array(dtype=vec3),
        radius: wp.array(dtype=real),
        fixed: wp.array(dtype=wp.int32),
        flag: wp.array(dtype=wp.int32),
        inv_w: vec3,
        z0: real,
        dims: wp.vec3i,
        heads: wp.array(dtype=wp.int32),
        next_in_cell: wp.array(dtype=wp.int32),
        lx: real,
        ly: real,
        allowance: wp.array(dtype=real),
        lists_increasing: int,
        cap: int,
        new_count: wp.array(dtype=wp.int32),
        candidates: wp.array(dtype=wp.int32),
        reference: wp.array(dtype=vec3),
        overflow: wp.array(dtype=wp.int32),
    ):
        """The partners of grain i at this build (the grains j within r_i + r_j + a_i + a_j), sorted, into
        slots ``i (cap + 1)`` on of ``candidates``, and their number into ``new_count[i]`` (only when a
        rebuild is due). The rows themselves are written by ``fill_rows`` once the offsets are known."""
        i = wp.tid()
        if flag[0] == 0:
            return
        xi = x[i]
        reference[i] = xi
        if fixed[i] != 0:
            new_count[i] = 0
            return
        ri = radius[i] + allowance[i]
        c = cell_of(xi, inv_w, z0, dims)
        n_cells = dims[0] * dims[1] * dims[2]
        # the mobile partners of row i have j < i: in lists of increasing index the walk stops at the first
        # j >= i (half the candidates never visited); lists in any order (CUDA) are walked to the end
        stop = wp.where(lists_increasing != 0, i, x.shape[0])
        tmp = i * (cap + 1)  # cap slots and the scratch slot of a full row
        count = int(0)
        for ox in range(wp.min(3, dims[0])):
            cx = wrap_index(c[0] - 1 + ox, dims[0])
            for oy in range(wp.min(3, dims[1])):
                cy = wrap_index(c[1] - 1 + oy, dims[1])
                for oz in range(3):
                    cz = c[2] - 1 + oz
                    if cz >= 0 and cz < dims[2]:
                        cell = (cz * dims[1] + cy) * dims[0] + cx
                        # every candidate is written to the next free slot and kept only if it belongs
                        # to the row (a select, not a branch: most candidates fail the test, unpredictably)
                        j = heads[cell]
                        while j >= 0 and j < stop:
                            b = minimum_image(x[j] - xi, lx, ly)
                            reach = ri + radius[j] + allowance[j]
                            near = wp.where(wp.dot(b, b) < reach * reach, wp.where(j < i, 1, 0), 0)
                            candidates[tmp + wp.min(count, cap)] = j
                            count = count + near
                            j = next_in_cell[j]
                        j = heads[n_cells + cell]
                        while j >= 0:
                            b = minimum_image(x[j] - xi, lx, ly)
                            reach = ri + radius[j] + allowance[j]
                            near = wp.where(wp.dot(b, b) < reach * reach, 1, 0)
                            candidates[tmp + wp.min(count, cap)] = j
                            count = count + near
                            j = next_in_cell[j]
        if count > cap:
            overflow[0] = 1
            count = cap
        sort_row(candidates, tmp, count)
        new_count[i] = count

    @wp.kernel
    def block_totals(
        flag: wp.array(dtype=wp.int32), count: wp.array(dtype=wp.int32), n: int, block: int,
        totals: wp.array(dtype=wp.int32),
    ):
        """The number of pairs in rows ``b block`` to ``(b + 1) block - 1`` (first pass of the row offsets)."""
        b = wp.tid()
        if flag[0] == 0:
            return
        total = int(0)
        for i in range(b * block, wp.min(n, (b + 1) * block)):
            total = total + count[i]
        totals[b] = total

    @wp.kernel
    def block_starts(flag: wp.array(dtype=wp.int32), totals: wp.array(dtype=wp.int32), blocks: int):
        """Turn the block totals into the offsets of the blocks' first rows, in place (one thread)."""
        if flag[0] == 0:
            return
        start = int(0)
        for b in range(blocks):
            total = totals[b]
            totals[b] = start
            start = start + total

    @wp.kernel
    def row_starts(
        flag: wp.array(dtype=wp.int32), count: wp.array(dtype=wp.int32), n: int, block: int,
        totals: wp.array(dtype=wp.int32), start: wp.array(dtype=wp.int32),
    ):
        """``start[i]``: the slot of row i's first pair in the compact rows (an exclusive scan of the
        counts, block by block); ``start[n]`` is the number of pairs."""
        b = wp.tid()
        if flag[0] == 0:
            return
        s = totals[b]
        last = wp.min(n, (b + 1) * block)
        for i in range(b * block, last):
            start[i] = s
            s = s + count[i]
        if last == n:
            start[n] = s

    @wp.kernel
    def fill_rows(
        inv_mass: wp.array(dtype=real),
        flag: wp.array(dtype=wp.int32),
        cap: int,
        count: wp.array(dtype=wp.int32),
        start: wp.array(dtype=wp.int32),
        nb: wp.array(dtype=wp.int32),
        spring: wp.array(dtype=vec3),
        new_count: wp.array(dtype=wp.int32),
        new_start: wp.array(dtype=wp.int32),
        candidates: wp.array(dtype=wp.int32),
        new_nb: wp.array(dtype=wp.int32),
        new_spring: wp.array(dtype=vec3),
        k_n: real,
        zeta: real,
        damping: wp.array(dtype=real),
    ):
        """Write the new row of grain i from its sorted candidates: each pair already in its old row (also
        sorted: one merge) keeps its tangential spring, a new pair starts with none; the dashpot of each
        pair is stored with it. Reads the old rows, writes the new ones beside them (``commit_rows`` moves
        them in once every row is written)."""
        i = wp.tid()
        if flag[0] == 0:
            return
        old = start[i]
        old_count = count[i]
        out = new_start[i]
        tmp = i * (cap + 1)
        inv_mi = inv_mass[i]
        m = int(0)
        for k in range(new_count[i]):
            j = candidates[tmp + k]
            while m < old_count:
                if nb[old + m] >= j:
                    break
                m = m + 1
            s = vec3(real(0.0))
            if m < old_count:
                if nb[old + m] == j:
                    s = spring[old + m]
            new_nb[out + k] = j
            new_spring[out + k] = s
            damping[out + k] = pair_damping(inv_mi, inv_mass[j], k_n, zeta)

    @wp.kernel
    def commit_rows(
        flag: wp.array(dtype=wp.int32),
        n: int,
        count: wp.array(dtype=wp.int32),
        start: wp.array(dtype=wp.int32),
        nb: wp.array(dtype=wp.int32),
        spring: wp.array(dtype=vec3),
        new_count: wp.array(dtype=wp.int32),
        new_start: wp.array(dtype=wp.int32),
        new_nb: wp.array(dtype=wp.int32),
        new_spring: wp.array(dtype=vec3),
    ):
        """Make the new rows of grain i the current ones."""
        i = wp.tid()
        if flag[0] == 0:
            return
        s = new_start[i]
        for k in range(s, s + new_count[i]):
            nb[k] = new_nb[k]
            spring[k] = new_spring[k]
        count[i] = new_count[i]
        start[i] = s
        if i == n - 1:
            start[n] = new_start[n]

    @wp.kernel
    def fill_damping(
        inv_mass: wp.array(dtype=real),
        nb_count: wp.array(dtype=wp.int32),
        start: wp.array(dtype=wp.int32),
        nb: wp.array(dtype=wp.int32),
        k_n: real,
        zeta: real,
        damping: wp.array(dtype=real),
    ):
        """The dashpot (kg/s) of every pair of row i, as ``fill_rows`` stores it (after a restore or a sort)."""
        i = wp.tid()
        row = start[i]
        for k in range(row, row + nb_count[i]):
            damping[k] = pair_damping(inv_mass[i], inv_mass[nb[k]], k_n, zeta)

    @wp.kernel
    def contact_forces(
        x: wp.array(dtype=vec3),
        v: wp.array(dtype=vec3),
        w: wp.array(dtype=vec3),
        radius: wp.array(dtype=real),
        nb_count: wp.array(dtype=wp.int32),
        start: wp.array(dtype=wp.int32),
        nb: wp.array(dtype=wp.int32),
        spring: wp.array(dtype=vec3),
        damping: wp.array(dtype=real),
        lx: real,
        ly: real,
        k_n: real,
        k_t: real,
        mu: real,
        dt: real,
        force: wp.array(dtype=vec3),
        torque: wp.array(dtype=vec3),
    ):
        """Compute the contacts of the row of grain i, updating their springs, and add their forces and
        torques to both grains (``force`` and ``torque`` are zero on entry: ``integrate`` clears them).
        Rows of fixed grains are empty. Row i is slots ``start[i]`` to ``start[i] + nb_count[i] - 1`` of the
        compact pair arrays, so a step streams only the pairs that exist."""
        i = wp.tid()
        count = nb_count[i]
        if count == 0:
            return
        xi = x[i]
        ri = radius[i]
        vi = v[i]
        wi = w[i]
        f = vec3(real(0.0))
        t = vec3(real(0.0))
        row = start[i]
        for k in range(row, row + count):
            j = nb[k]
            b = minimum_image(x[j] - xi, lx, ly)
            rj = radius[j]
            reach = ri + rj
            d2 = wp.dot(b, b)
            if d2 < reach * reach:
                fc, tc, tc_j, s = contact_response(
                    b, d2, ri, rj, vi, v[j], wi, w[j], spring[k], k_n, damping[k], k_t, mu, dt
                )
                spring[k] = s
                f = f + fc
                t = t + tc
                wp.atomic_sub(force, j, fc)
                wp.atomic_add(torque, j, tc_j)
            else:
                spring[k] = vec3(real(0.0))
        wp.atomic_add(force, i, f)
        wp.atomic_add(torque, i, t)

    @wp.kernel
    def integrate(
        x: wp.array(dtype=vec3),
        v: wp.array(dtype=vec3),
        w: wp.array(dtype=vec3),
        force: wp.array(dtype=vec3),
        torque: wp.array(dtype=vec3),
        external_force: wp.array(dtype=vec3),
        inv_mass: wp.array(dtype=real),
        inv_inertia: wp.array(dtype=real),
        fixed: wp.array(dtype=wp.int32),
        reference: wp.array(dtype=vec3),
        gravity: vec3,
        dt: real,
        lx: real,
        ly: real,
        allowance: wp.array(dtype=real),
        flag: wp.array(dtype=wp.int32),
        status: wp.array(dtype=wp.int32),
        step: wp.array(dtype=wp.int64),
    ):
        """Semi-implicit Euler (leapfrog) update of grain i; raises the rebuild flag once it has drifted more than
        its allowance since the last build.

        ``v += dt ((F_contact + F_external) / m + g)``, ``omega += dt T / I``, ``x += dt v``, x and y
        wrapped into the cell. ``status[0] = 1`` marks a
        non-finite state. Contact and external forces and torques are cleared for the next step."""
        i = wp.tid()
        if i == 0:
            step[0] = step[0] + wp.int64(1)
        zero = vec3(real(0.0))
        f = force[i] + external_force[i]
        tq = torque[i]
        force[i] = zero
        torque[i] = zero
        external_force[i] = zero
        if fixed[i] != 0:
            return
        vi = v[i] + (f * inv_mass[i] + gravity) * dt
        wi = w[i] + tq * (inv_inertia[i] * dt)
        xi = x[i] + vi * dt
        px = xi[0]
        py = xi[1]
        if px >= lx:
            px = px - lx
        elif px < real(0.0):
            px = px + lx
        if py >= ly:
            py = py - ly
        elif py < real(0.0):
            py = py + ly
        xi = vec3(px, py, xi[2])
        x[i] = xi
        v[i] = vi
        w[i] = wi
        drift = minimum_image(xi - reference[i], lx, ly)
        a = allowance[i]
        if wp.dot(drift, drift) > a * a:
            flag[0] = 1
        if not wp.isfinite(wp.dot(xi, xi) + wp.dot(vi, vi) + wp.dot(wi, wi)):
            status[0] = 1

    @wp.kernel
    def touching_rows(
        x: wp.array(dtype=vec3),
        radius: wp.array(dtype=real),
        nb_count: wp.array(dtype=wp.int32),
        start: wp.array(dtype=wp.int32),
        nb: wp.array(dtype=wp.int32),
        lx: real,
        ly: real,
        touching: wp.array(dtype=wp.int32),
        overlap: wp.array(dtype=real),
    ):
        """The number of touching pairs in the row of grain i (for :func:`contact_report`'s offsets) and their
        largest overlap (m; 0 when none touches)."""
        i = wp.tid()
        xi = x[i]
        ri = radius[i]
        count = int(0)
        worst = real(0.0)
        row = start[i]
        for k in range(row, row + nb_count[i]):
            j = nb[k]
            b = minimum_image(x[j] - xi, lx, ly)
            reach = ri + radius[j]
            d2 = wp.dot(b, b)
            if d2 < reach * reach:
                count = count + 1
                worst = wp.max(worst, reach - wp.sqrt(d2))
        touching[i] = count
        overlap[i] = worst

    @wp.kernel
    def contact_report(
        x: wp.array(dtype=vec3),
        v: wp.array(dtype=vec3),
        w: wp.array(dtype=vec3),
        radius: wp.array(dtype=real),
        inv_mass: wp.array(dtype=real),
        nb_count: wp.array(dtype=wp.int32),
        start: wp.array(dtype=wp.int32),
        nb: wp.array(dtype=wp.int32),
        spring: wp.array(dtype=vec3),
        lx: real,
        ly: real,
        k_n: real,
        zeta: real,
        k_t: real,
        mu: real,
        dt: real,
        offset: wp.array(dtype=wp.int32),
        out_j: wp.array(dtype=wp.int32),
        out_force: wp.array(dtype=vec3),
        out_branch: wp.array(dtype=vec3),
        out_overlap: wp.array(dtype=real),
    ):
        """The touching pairs of row i, written from ``offset[i]`` on in row order: the partner j, the force
        on i by j that the next step applies (N), the branch vector (m) and the overlap (m)."""
        i = wp.tid()
        m = offset[i]
        xi = x[i]
        ri = radius[i]
        row = start[i]
        for k in range(row, row + nb_count[i]):
            j = nb[k]
            b = minimum_image(x[j] - xi, lx, ly)
            reach = ri + radius[j]
            d2 = wp.dot(b, b)
            if d2 < reach * reach:
                c_n = pair_damping(inv_mass[i], inv_mass[j], k_n, zeta)
                fc, tc, tc_j, s = contact_response(
                    b, d2, ri, radius[j], v[i], v[j], w[i], w[j], spring[k], k_n, c_n, k_t, mu, dt
                )
                out_j[m] = j
                out_force[m] = fc
                out_branch[m] = b
                out_overlap[m] = reach - wp.sqrt(d2)
                m = m + 1

    @wp.kernel
    def linear_drag(v: wp.array(dtype=vec3), inv_mass: wp.array(dtype=real), rate: real, f: wp.array(dtype=vec3)):
        """Add the linear drag ``-m v rate`` (N, ``rate`` in 1/s) to the force on each mobile grain."""
        i = wp.tid()
        if inv_mass[i] > real(0.0):
            f[i] = f[i] - v[i] * (rate / inv_mass[i])

    return SimpleNamespace(
        vec3=vec3,
        linear_drag=linear_drag,
        clear_cells=clear_cells,
        link_cells=link_cells,
        close_rebuild=close_rebuild,
        gather_candidates=gather_candidates,
        block_totals=block_totals,
        block_starts=block_starts,
        row_starts=row_starts,
        fill_rows=fill_rows,
        commit_rows=commit_rows,
        fill_damping=fill_damping,
        contact_forces=contact_forces,
        integrate=integrate,
        touching_rows=touching_rows,
        contact_report=contact_report,
    )


#: both variants are created at import so that the module (and its kernel cache entry) never changes
KERNELS = {"float64": dem_kernels(wp.float64), "float32": dem_kernels(wp.float32)}
