"""The Euler-Lagrange bedload simulation: DEM grains coupled both ways with the 1D fluid column.

Sequence (as in YADE's HydroForceEngine set-up): build the bed (fixed rough bottom + rain deposition), spin
up the fluid over the still bed to its steady state, then run coupled. Each fluid period dt_f:

1. the DEM advances dt_f / dt_DEM steps; at every step the grains get drag and buoyancy from the current
   fluid profile (:mod:`bedload.coupling.fluid_forces`), which also accumulates the drag each grain felt;
2. the operations scheduled for that period fire (:mod:`bedload.coupling.operations`): first the fluid
   update (phi(z), the time-averaged drag density and the drag coefficient from the grains' exact sliced
   volumes, one implicit fluid step), then time series, steady-state detection, profile sampling, checks,
   checkpoints, VTK, log and progress.

The drag density handed to the fluid is the time average of what the grains felt, written implicitly as
beta (u - v_eff) with v_eff = u_old - D / beta: the fluid loses exactly D at the velocity the grains saw, and
the beta (u_new - u_old) remainder is the implicit stabilisation of a stiff coupling.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from bedload.case import Case
from bedload.coarse import SliceGrid
from bedload.coarse.kernels import DeviceProfiles
from bedload.coupling.averaging import ProfileTransfer, hat_density, lump_into_fluid, particle_profiles
from bedload.coupling.fluid_forces import FLUID_FORCE_KERNELS
from bedload.coupling.schedule import Operation
from bedload.errors import InputError
from bedload.fluid import FluidColumn
from bedload.laws.drag import drag_force, drag_speed_product, hindrance
from bedload.laws.transport import einstein_number
from bedload.warp_runtime import init_warp

wp = init_warp()

PHASES = ("spinup", "averaging", "done")

GRAIN_COPIES = ("positions", "velocities", "radii")
"""The host copies of the grains that :meth:`CoupledSimulation.fluid_update` keeps in ``sim.last``, in the
order :meth:`CoupledSimulation._particle_arrays` returns them."""

PHI_CAP = 0.9
"""Largest phi handed to the fluid and to the hindrance of the drag: the fixed rough-bottom spheres may
overlap one another, so their slices can exceed any packing; the cap keeps (1 - phi)^-n finite there."""


COUPLED_SKINS = (0.1, 0.6, 40)
"""Verlet skins of the coupled runs: (skin of a grain at rest / d, largest skin / d, horizon in steps). At
each neighbour build a grain gets the skin it needs to last the horizon at its current speed, between the two
(:class:`bedload.dem.DemParams`). In a coupled run the saltating grains at the bed surface (~1.6 m/s) cross
half of one uniform skin of 0.1 d in ~5 steps and forced a rebuild of every row that often, while the bed
under them barely moves: with one skin of 0.3 d a rebuild came every 12.4 steps (el_h9), with these per-grain
skins one comes every 24 steps and the rows are 25 % shorter (3.5 instead of 4.6 entries per grain),
because the bed keeps the small skin (el_h9: 15 % less CPU per coupled step; docs/commands/bench.md). The
skins decide only which pairs are watched, never a force: trajectories are the same to the bit."""


def dem_params(case: Case):
    """The DEM parameters of a case (stiffness from the case or the rigid-grain rule; skins COUPLED_SKINS,
    the largest one reduced where the cell is too small for it)."""
    from bedload.dem import DemParams

    derived = case.derived()
    lx, ly = case.cell_size
    p = case.particles
    rest, most, horizon = COUPLED_SKINS
    skin = rest * p.diameter
    max_skin = max(min(most * p.diameter, min(lx, ly) / 3.0 - p.diameter), skin)
    return DemParams(diameter=p.diameter, density=p.density, restitution=p.restitution, friction=p.friction,
                     stiffness_n=derived.stiffness, time_step=None, gravity=case.gravity_vector,
                     cell_x=lx, cell_y=ly, step_fraction=p.time_step_fraction, skin=skin, max_skin=max_skin,
                     skin_horizon=horizon)


class CoupledSimulation:
    """A coupled run of one case. Build with :meth:`create` (new bed) or :meth:`from_checkpoint`."""

    def __init__(self, case: Case, system, fluid: FluidColumn, device: str = "cpu"):
        self.case = case
        self.system = system
        self.fluid = fluid
        self.device = device
        d = case.d
        lx, ly = case.cell_size
        self.grid = SliceGrid.from_bounds(0.0, fluid.height, case.numerics.slice_thickness * d, lx, ly)
        self.transfer = ProfileTransfer(self.grid, fluid.z)
        self.profiles = DeviceProfiles(self.grid, device)  # phi, <v>^s and the stresses on the slices
        self.period = 0                          # completed fluid periods
        self.phase = "spinup"
        self.averaging_start = None              # period at which averaging began
        self.steady_reached = False
        self.averaging_periods = int(round(case.numerics.averaging_duration / case.numerics.fluid_period))
        self.operations: list[Operation] = []
        self.series: dict[str, list[float]] = {"time": [], "qs": [], "qs_star": [], "shields": []}
        self.last: dict[str, np.ndarray] = {}    # profiles of the last fluid update (slices)
        dt_f = case.numerics.fluid_period
        self.steps_per_period = max(1, int(math.ceil(dt_f / system.params.time_step - 1e-9)))
        self.wall_time = 0.0
        self._setup_fluid_forces()

    # --- construction --------------------------------------------------------------------------------
    @classmethod
    def create(cls, case: Case, device: str = "cpu", log=print) -> "CoupledSimulation":
        """Deposit the bed, spin up the fluid over it and return a simulation ready to run."""
        from bedload.dem import build_bed

        params = dem_params(case)
        n_mobile = case.derived().mobile_particles
        friction = case.numerics.deposition_friction
        log(f"building the bed: {n_mobile} mobile grains rained onto a rough bottom (seed {case.numerics.seed}, "
            f"friction {friction:g} while depositing)")
        started = time.perf_counter()
        info = build_bed(params, n_mobile, seed=case.numerics.seed, device=device, friction=friction)
        system = info.system
        log(f"bed deposited in {time.perf_counter() - started:.1f} s: packing {info.packing_fraction:.3f}, "
            f"bed top {info.bed_top / case.d:.2f} d")
        fluid = FluidColumn.from_case(case)
        if fluid.height <= info.bed_top + case.d:
            raise InputError(f"channel.water_depth: the free surface ({fluid.height:.4g} m) must lie above the "
                             f"deposited bed ({info.bed_top:.4g} m)")
        sim = cls(case, system, fluid, device)
        sim.spin_up_fluid(log)
        return sim

    def spin_up_fluid(self, log=print) -> None:
        """Steady fluid over the still bed: Picard on the grain drag coefficients (v = 0), with the grains'
        reaction spread on the fluid nodes as the force kernel spreads it."""
        pos, vel, radii = self._particle_arrays()
        f = self.case.fluid
        law = self.case.drag_law
        z = self.fluid.z
        _, prof = particle_profiles(self.grid, pos[:, 2], radii, vel)
        phi = np.minimum(self.transfer.average(prof["phi"]), PHI_CAP)
        self._phi_nodes = phi
        k = None
        for _ in range(60):
            u_p = self.fluid.interpolate(pos[:, 2])
            factor = self.fluid.interpolate(pos[:, 2], self.hindrance_nodes(phi))
            k_new = 0.5 * f.density * math.pi * self.case.d**2 / 4 * drag_speed_product(
                np.abs(u_p), self.case.d, f.viscosity, law=law, hindrance_factor=factor)
            k = k_new if k is None else 0.5 * (k + k_new)     # under-relaxed: the plain iteration oscillates
            beta = hat_density(z, pos[:, 2], k, self.grid.area)
            u_before = self.fluid.u.copy()
            self.fluid.steady(phi=phi, beta=beta, vp=0.0)
            change = np.max(np.abs(self.fluid.u - u_before)) / max(np.max(np.abs(self.fluid.u)), 1e-12)
            if change < 1e-6:
                break
        self._upload_fluid()
        theta = self.fluid.shields_number(self.case.particles.density, self.case.d, phi)
        log(f"fluid spun up over the still bed: surface velocity {self.fluid.u[-1]:.3f} m/s, "
            f"Shields number {theta:.3f}")

    # --- fluid forces on the grains -----------------------------------------------------------------
    def _setup_fluid_forces(self):
        s = self.system
        self._real = wp.float64 if s.params.dtype == "float64" else wp.float32
        self._kernels = FLUID_FORCE_KERNELS[s.params.dtype]
        n = s.n
        self._node_drag = wp.zeros(self.fluid.z.size, dtype=self._real, device=self.device)
        self._node_coefficient = wp.zeros(self.fluid.z.size, dtype=self._real, device=self.device)
        self._steps_accumulated = 0
        self._phi_nodes = getattr(self, "_phi_nodes", np.zeros(self.fluid.z.size))
        self._u_dev = wp.array(self.fluid.u, dtype=self._real, device=self.device)
        self._hindrance_dev = wp.array(self.hindrance_nodes(), dtype=self._real, device=self.device)
        f = self.case.fluid
        law = self.case.drag_law
        d = self.case.d
        g_cos = -self.case.gravity_vector[2]
        real = self._real
        z = self.fluid.z
        dz = float(z[1] - z[0])
        if not np.allclose(np.diff(z), dz, rtol=1e-9):
            raise InputError("fluid grid: the coupled model needs uniform fluid cells")
        args = [real(dz), int(z.size), real(0.5 * f.density * math.pi * d**2 / 4), real(law.inertial),
                real(law.viscous * f.viscosity / d), real(f.density * math.pi * d**3 / 6 * g_cos)]

        def hook(system):
            wp.launch(self._kernels.fluid_force, dim=system.n, device=self.device,
                      inputs=[system.positions, system.velocities, self._u_dev, self._hindrance_dev, *args,
                              system.external_force, self._node_drag, self._node_coefficient])
        s.add_force_hook(hook)

    def _upload_fluid(self):
        self._u_dev.assign(wp.array(self.fluid.u, dtype=self._real, device=self.device))
        self._hindrance_dev.assign(wp.array(self.hindrance_nodes(), dtype=self._real, device=self.device))

    def hindrance_nodes(self, phi_nodes: np.ndarray | None = None) -> np.ndarray:
        """The drag hindrance (1 - phi)^(-n) on the fluid nodes (phi capped at PHI_CAP), which the grains
        interpolate at their centres."""
        phi = self._phi_nodes if phi_nodes is None else phi_nodes
        return hindrance(np.minimum(phi, PHI_CAP), self.case.drag_law)

    def take_drag_averages(self) -> tuple[np.ndarray, np.ndarray]:
        """The grains' reaction on the fluid nodes averaged over the steps since the last call: the drag
        density (N/m^3) and the coupling coefficient beta (kg m^-3 s^-1), both per unit volume of the node's
        control volume, so that sum_j D_j w_j A is the mean streamwise drag the grains felt (N)."""
        steps = max(self._steps_accumulated, 1)
        z, area = self.fluid.z, self.grid.area
        drag = lump_into_fluid(self._node_drag.numpy().astype(float) / steps, z, area)
        beta = lump_into_fluid(self._node_coefficient.numpy().astype(float) / steps, z, area)
        self._node_drag.zero_()
        self._node_coefficient.zero_()
        self._steps_accumulated = 0
        return drag, beta

    # --- state access ----------------------------------------------------------------------------------
    def _particle_arrays(self):
        pos = self.system.positions.numpy().astype(float)
        vel = self.system.velocities.numpy().astype(float)
        radii = self.system.radii.numpy().astype(float)
        return pos, vel, radii

    @property
    def time(self) -> float:
        """Simulated coupled time (s)."""
        return self.period * self.case.numerics.fluid_period

    def transport_scalars(self, phi, vx) -> tuple[float, float]:
        """(Qs in m^2/s, Qs*) from slice profiles."""
        qs = float(np.sum(phi * vx) * self.grid.dz)
        p, f = self.case.particles, self.case.fluid
        return qs, float(einstein_number(qs, p.diameter, p.density, f.density))

    def fluid_update(self) -> None:
        """Average the grains onto the slices, advance the fluid one period, hand u_f(z) back."""
        pos, vel, radii = self._particle_arrays()
        drag_nodes, beta = self.take_drag_averages()
        phi_slices, v_slices = self.profiles.solid_profiles(pos, radii, vel)
        phi = np.minimum(self.transfer.average(phi_slices), PHI_CAP)
        u_old = self.fluid.u
        v_eff = np.where(beta > 0, u_old - drag_nodes / np.where(beta > 0, beta, 1.0), 0.0)
        state = self.fluid.step(self.case.numerics.fluid_period, phi=phi, beta=beta, vp=v_eff)
        self._phi_nodes = phi
        self._upload_fluid()
        self.last = {"positions": pos, "velocities": vel, "radii": radii,
                     "phi": phi_slices, "vx_p": v_slices[:, 0],
                     "drag_density": np.interp(self.grid.centres, self.fluid.z, drag_nodes),
                     "drag_density_nodes": drag_nodes, "beta_nodes": beta,
                     "reynolds_stress_faces": state.reynolds_stress, "viscous_stress_faces": state.viscous_stress,
                     "phi_nodes": phi}

    def particle_snapshot(self) -> dict:
        """The grains now: positions, velocities, radii, phi and <v>^s on the slices (from their exact sliced
        volumes), and the fluid profile (u, phi at the nodes) they are feeling."""
        pos, vel, radii = self._particle_arrays()
        phi, v = self.profiles.solid_profiles(pos, radii, vel)
        return {"positions": pos, "velocities": vel, "radii": radii, "phi": phi, "v": v,
                "fluid_felt": (self.fluid.u.copy(), self._phi_nodes.copy())}

    def external_forces(self, positions, velocities, masses, fluid_felt) -> np.ndarray:
        """Gravity + buoyancy + drag (N, shape (M, 3)) on grains in the fluid profile ``fluid_felt`` (u and phi
        at the nodes): the same laws and interpolation as the force kernel (:mod:`bedload.coupling.fluid_forces`),
        on the host, for the particle momentum balance."""
        f = self.case.fluid
        z = positions[:, 2]
        u_felt, phi_felt = fluid_felt
        u = self.fluid.interpolate(z, u_felt)
        factor = self.fluid.interpolate(z, self.hindrance_nodes(phi_felt))
        slip = np.column_stack((u, np.zeros_like(u), np.zeros_like(u))) - velocities
        forces = drag_force(slip, self.case.d, f.density, f.viscosity, law=self.case.drag_law,
                            hindrance_factor=factor)
        g = np.asarray(self.case.gravity_vector)
        forces += masses[:, None] * g[None, :]
        forces[:, 2] -= f.density * np.pi * self.case.d**3 / 6.0 * g[2]
        return forces

    def shields_number(self) -> float:
        r = self.last["reynolds_stress_faces"]
        p, f = self.case.particles, self.case.fluid
        return float(np.max(r) / ((p.density - f.density) * 9.81 * p.diameter))

    # --- running -----------------------------------------------------------------------------------------
    def _run_period(self) -> None:
        """The DEM steps of one fluid period, stopping where intra-period operations sample the grains."""
        upcoming = self.period + 1
        stops = sorted(((op.offset(upcoming, self.steps_per_period), i) for i, op in enumerate(self.operations)
                        if getattr(op, "intra_period", False) and op.trigger(upcoming)))
        done = 0
        for offset, index in stops:
            self.system.run(offset - done)
            done = offset
            self.operations[index].sample_now(self)
        self.system.run(self.steps_per_period - done)

    def add(self, operation: Operation) -> Operation:
        self.operations.append(operation)
        return operation

    @property
    def total_periods_estimate(self) -> int:
        """Periods to the end if steady state were reached when it is (or will at the latest) be."""
        n = self.case.numerics
        if self.averaging_start is not None:
            return self.averaging_start + self.averaging_periods
        return int(round(n.max_spinup_duration / n.fluid_period)) + self.averaging_periods

    def run(self, until: float | None = None) -> None:
        """Run until the averaging is complete, or until the simulated time ``until`` (s)."""
        stop_period = None if until is None else int(round(until / self.case.numerics.fluid_period))
        try:
            while self.phase != "done" and (stop_period is None or self.period < stop_period):
                started = time.perf_counter()
                self._run_period()
                self._steps_accumulated += self.steps_per_period
                self.period += 1
                self.fluid_update()
                for op in self.operations:
                    if op.trigger(self.period):
                        op.act(self)
                self.wall_time += time.perf_counter() - started
        finally:
            for op in self.operations:
                op.finish(self)

    # --- checkpoints -----------------------------------------------------------------------------------
    checkpoint_path: Path | None = None
    log = staticmethod(print)

    def state(self) -> dict[str, np.ndarray]:
        """Everything needed to continue bit for bit (numpy arrays, keys prefixed by part)."""
        out = {f"dem/{k}": np.asarray(v) for k, v in self.system.state().items()}
        out["fluid/u"] = self.fluid.u.copy()
        out["fluid/phi_nodes"] = self._phi_nodes.copy()
        out["clock/period"] = np.array(self.period)
        out["clock/phase"] = np.array(PHASES.index(self.phase))
        out["clock/averaging_start"] = np.array(-1 if self.averaging_start is None else self.averaging_start)
        out["clock/steady_reached"] = np.array(self.steady_reached)
        out["clock/wall_time"] = np.array(self.wall_time)
        for key, values in self.series.items():
            out[f"series/{key}"] = np.asarray(values, dtype=float)
        for key, value in self.last.items():  # what the operations read of the last fluid update
            if key not in GRAIN_COPIES:           # (the grains themselves are in the DEM state)
                out[f"last/{key}"] = np.asarray(value)
        for op in self.operations:
            averager = getattr(op, "averager", None)
            if averager is not None:
                out.update({f"avg/{k}": np.asarray(v) for k, v in averager.state().items()})
        out["case/toml"] = np.array(self.case.to_toml())
        return out

    def save_checkpoint(self, failed: bool = False) -> Path | None:
        """Write :meth:`state` atomically to the run's checkpoint file (``failed=True``: a separate file)."""
        if self.checkpoint_path is None:
            return None
        from bedload.io.checkpoint import save_state

        path = self.checkpoint_path.with_name("failed_" + self.checkpoint_path.name) if failed else self.checkpoint_path
        return save_state(path, self.state())

    @classmethod
    def from_state(cls, case: Case, state: dict[str, np.ndarray], device: str = "cpu") -> "CoupledSimulation":
        """Rebuild a simulation from :meth:`state` (operations are added by the caller, then
        :meth:`restore_operations`)."""
        from bedload.dem import ParticleSystem

        if str(state["case/toml"]) != case.to_toml():
            raise InputError("resume: the case differs from the one the checkpoint was written with")
        dem_state = {k.removeprefix("dem/"): v for k, v in state.items() if k.startswith("dem/")}
        system = ParticleSystem.from_state(dem_params(case), dem_state, device=device)
        fluid = FluidColumn.from_case(case)
        fluid.u = state["fluid/u"].copy()
        sim = cls.__new__(cls)
        sim._phi_nodes = state["fluid/phi_nodes"].copy()
        cls.__init__(sim, case, system, fluid, device)
        sim.period = int(state["clock/period"])
        sim.phase = PHASES[int(state["clock/phase"])]
        start = int(state["clock/averaging_start"])
        sim.averaging_start = None if start < 0 else start
        sim.steady_reached = bool(state["clock/steady_reached"])
        sim.wall_time = float(state["clock/wall_time"])
        sim.series = {k.removeprefix("series/"): list(v) for k, v in state.items() if k.startswith("series/")}
        sim.last = {k.removeprefix("last/"): np.array(v) for k, v in state.items() if k.startswith("last/")}
        if sim.last:  # a checkpoint is written right after a fluid update: its grains are the DEM state's
            sim.last.update(zip(GRAIN_COPIES, sim._particle_arrays()))
        sim._restored = state
        return sim

    def restore_operations(self) -> None:
        """Give the operations added after :meth:`from_state` their saved state (the profile averager)."""
        state = getattr(self, "_restored", None)
        if not state:
            return
        avg = {k.removeprefix("avg/"): v for k, v in state.items() if k.startswith("avg/")}
        if avg:
            from bedload.coarse import BlockAverager

            for op in self.operations:
                if getattr(op, "averager", None) is not None:
                    op.averager = BlockAverager.from_state(avg)
        self._restored = None

    # --- per-grain constants ---------------------------------------------------------------------------
    @property
    def system_masses(self) -> np.ndarray:
        return np.full(self.system.n, self.case.derived().particle_mass)

    @property
    def system_fixed(self) -> np.ndarray:
        return self.system.fixed.numpy().astype(bool)
