"""A small coupled DEM-fluid run with your own operation: every 0.1 s it records the spanwise-averaged
streamwise velocity of the grains of the bed's top layer, in streamwise bins one diameter long.

    python examples/python/custom_operation.py [OUT]   (default OUT = out/examples/custom_operation)

Writes: top_layer_velocity.nc, top_layer_velocity.png, run/profiles.nc, run/timeseries.nc
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402

import bedload  # noqa: E402

HERE = Path(__file__).resolve().parent
out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/examples/custom_operation")
out.mkdir(parents=True, exist_ok=True)


class TopLayerVelocity(bedload.Operation):
    """<v_x> of the mobile grains whose centres lie within one diameter below the bed surface (the
    highest slice where the instantaneous phi reaches 0.3), averaged over y in streamwise bins of d."""

    every = 0.1   # simulated seconds between calls

    def __init__(self):
        self.times, self.rows = [], []

    def act(self, sim):
        d = sim.case.d
        slices = sim.slices()                          # phi and vx_p on the averaging slices, now
        dense = slices["z"].values[slices["phi"].values >= 0.3]
        surface = dense.max() if dense.size else 0.0
        grains = sim.particles()                       # positions (m) and velocities (m/s), now
        x, z = grains["position"].values[:, 0], grains["position"].values[:, 2]
        vx = grains["velocity"].values[:, 0]
        top = ~grains["fixed"].values & (z > surface - d) & (z <= surface)
        length = sim.case.cell_size[0]
        edges = np.linspace(0.0, length, int(round(length / d)) + 1)
        index = np.clip(np.digitize(x[top] % length, edges) - 1, 0, edges.size - 2)
        counts = np.bincount(index, minlength=edges.size - 1)
        sums = np.bincount(index, weights=vx[top], minlength=edges.size - 1)
        with np.errstate(invalid="ignore"):
            self.rows.append(np.where(counts > 0, sums / np.maximum(counts, 1), np.nan))
        self.times.append(sim.time)
        self.edges = edges

    def state(self):
        """What the run's checkpoint keeps of this operation: a resumed run carries on with its records."""
        kept = {"times": np.array(self.times), "rows": np.array(self.rows)}
        if hasattr(self, "edges"):
            kept["edges"] = self.edges
        return kept

    def restore(self, state):
        self.times, self.rows = list(state["times"]), list(state["rows"])
        if "edges" in state:
            self.edges = state["edges"]

    def to_dataarray(self):
        centres = 0.5 * (self.edges[1:] + self.edges[:-1])
        return xr.DataArray(np.array(self.rows), dims=("time", "x"),
                            coords={"time": ("time", self.times, {"units": "s"}),
                                    "x": ("x", centres, {"units": "m", "long_name": "streamwise bin centre"})},
                            name="vx_top_layer",
                            attrs={"units": "m/s", "long_name": "spanwise-averaged streamwise velocity of the "
                                   "top-layer grains"})


case = bedload.load_case(HERE.parent / "cases" / "demo.toml", **{
    "numerics.max_spinup_duration": 1.0,     # s: a short example; the demo case waits up to 4 s
    "numerics.averaging_duration": 1.0,
    "numerics.block_duration": 0.5,
})
sim = bedload.CoupledSimulation(case, out / "run")     # deposits the bed and spins up the fluid
recorder = sim.add(TopLayerVelocity())
profiles, timeseries = sim.run()

top = recorder.to_dataarray()
top.to_netcdf(out / "top_layer_velocity.nc", engine="h5netcdf")
fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
top.mean("x").plot(ax=axes[0], marker="o")
axes[0].set(title="top layer, averaged over x and y", ylabel="<v_x> (m/s)")
top.plot(ax=axes[1], x="x", y="time")
axes[1].set(title="spanwise average in streamwise bins")
fig.savefig(out / "top_layer_velocity.png", dpi=100)

print(f"{top.sizes['time']} records, every {TopLayerVelocity.every} s; mean top-layer velocity "
      f"{float(top.mean()):.3f} m/s; run: Qs* = {float(profiles['qs_star']):.3f}, "
      f"theta = {float(profiles['shields']):.3f}")
print(f"wrote {out / 'top_layer_velocity.nc'}, {out / 'top_layer_velocity.png'} and {out / 'run'}/")
