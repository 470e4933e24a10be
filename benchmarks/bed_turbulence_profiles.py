"""Profiles of the bed-turbulence fix: phi, v_p, R_xz, the mixing length and the granular stresses inside the
bed, for runs before and after (and YADE's phi, v_p when given), aligned on the bed surface.

    python benchmarks/bed_turbulence_profiles.py LABEL=RUN [LABEL=RUN ...] [--yade DIR] \
        --out docs/validation/el_h13_bed_turbulence.png

RUN is a ``bedload run`` directory (``profiles.nc``; ``analysis.nc`` adds tau_p and P_p); the closure of each
run (``literal`` for bedload 0.1, ``envelope`` since) is given as LABEL=RUN:closure (default envelope). The
mixing length is that of the time-averaged phi on the fluid grid (l_m is not averaged in time by the run).
The bed surface is the highest elevation where phi = 0.3. Prints a table at 1, 2 and 4 d below it.
"""

from __future__ import annotations

import argparse
import tomllib
from pathlib import Path

import numpy as np
import xarray as xr

from bedload.case import case_from_dict
from bedload.coarse import bed_surface
from bedload.fluid.column import mixing_length
from coupling_stability import literal_mixing_length   # bedload 0.1's closure, one copy






def load(spec: str):
    label, rest = spec.split("=", 1)
    path, _, closure = rest.partition(":")
    run = Path(path)
    ds = xr.open_dataset(run / "profiles.nc")
    d = case_from_dict(tomllib.loads(ds.attrs["case"])).d
    z = ds["z"].values
    phi = ds["phi"].values
    out = {"label": label, "z": z, "d": d, "phi": phi, "vx_p": ds["vx_p"].values,
           "reynolds_stress": ds["reynolds_stress"].values, "qs_star": float(ds["qs_star"]),
           "shields": float(ds["shields"])}
    # l_m of the time-averaged phi on a d/10 grid
    zf = np.arange(0.0, z[-1], d / 10.0)
    phif = np.interp(zf, z, phi)
    out["mixing_length"] = np.interp(z, zf, (literal_mixing_length if closure == "literal" else mixing_length)(zf, phif))
    analysis = run / "analysis.nc"
    if analysis.exists():
        an = xr.open_dataset(analysis)
        out["tau_p"] = np.interp(z, an["z"].values, an["tau_p"].values)
        out["p_p"] = np.interp(z, an["z"].values, an["p_p"].values)
    out["surface"] = bed_surface(z, phi)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+")
    parser.add_argument("--yade", type=Path, help="a yade_side_by_side.py output directory")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [load(spec) for spec in args.runs]
    panels = [("phi", "phi"), ("vx_p", "v_p (m/s)"), ("reynolds_stress", "R_xz (Pa)"),
              ("mixing_length", "l_m / d"), ("tau_p", "tau_p (Pa)"), ("p_p", "P_p (Pa)")]
    fig, axes = plt.subplots(1, len(panels), figsize=(3.0 * len(panels), 5.0), sharey=True)
    print("| run | theta | Qs* | level | phi | v_p (m/s) | R_xz (Pa) | l_m / d |")
    print("|---|---|---|---|---|---|---|---|")
    for run in runs:
        rel = (run["z"] - run["surface"]) / run["d"]
        for ax, (name, title) in zip(axes, panels):
            if name in run:
                values = run[name] / run["d"] if name == "mixing_length" else run[name]
                ax.plot(values, rel, label=f"{run['label']} (Qs* {run['qs_star']:.2f}, theta {run['shields']:.3f})")
        for depth in (1.0, 2.0, 4.0):
            zz = run["surface"] - depth * run["d"]
            at = {k: float(np.interp(zz, run["z"], run[k])) for k in ("phi", "vx_p", "reynolds_stress", "mixing_length")}
            print(f"| {run['label']} | {run['shields']:.3f} | {run['qs_star']:.3f} | surface - {depth:g} d | "
                  f"{at['phi']:.3f} | {at['vx_p']:.4f} | {at['reynolds_stress']:.3g} | {at['mixing_length'] / run['d']:.3f} |")
    if args.yade:
        y = np.load(args.yade / "yade_profiles.npz")
        z_d, phi = y["z_d"], y["phi"]
        surface = bed_surface(z_d, phi)
        axes[0].plot(phi, z_d - surface, "k--", label="YADE")
        axes[1].plot(np.where(phi > 1e-3, y["vx_p"], np.nan), z_d - surface, "k--", label="YADE")
    for ax, (_, title) in zip(axes, panels):
        ax.set_xlabel(title)
        ax.axhline(0.0, color="0.7", lw=0.5)
    axes[0].set_ylabel("(z - bed surface) / d")
    axes[0].set_ylim(-9, 6)
    axes[1].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_name(args.out.stem + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    tmp.replace(args.out)
    print(f"figure: {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
