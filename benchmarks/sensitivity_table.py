"""A table of coupled runs against a reference run: theta and Qs* with their standard errors, and the RMS of
the phi(z) and v_p(z) differences from the reference (profiles aligned on the bed surface, the highest
level where phi = 0.3, over 6 d below to 4 d above it; v_p where either run has phi > 0.01), with the mean
standard error of v_p there for scale.

    python benchmarks/sensitivity_table.py REF_LABEL=RUN LABEL=RUN ...
"""

from __future__ import annotations

import sys
import tomllib

import numpy as np
import xarray as xr

from bedload.case import case_from_dict
from bedload.coarse import bed_surface




def load(spec):
    label, path = spec.split("=", 1)
    ds = xr.open_dataset(f"{path}/profiles.nc")
    d = case_from_dict(tomllib.loads(ds.attrs["case"])).d
    z = ds["z"].values / d
    return {"label": label, "z": z, "phi": ds["phi"].values, "vx": np.nan_to_num(ds["vx_p"].values),
            "vx_se": np.nan_to_num(ds["vx_p_stderr"].values) if "vx_p_stderr" in ds else np.zeros_like(z),
            "theta": float(ds["shields"]), "theta_se": float(ds["shields_stderr"]),
            "qs": float(ds["qs_star"]), "qs_se": float(ds["qs_star_stderr"]),
            "surface": bed_surface(z, ds["phi"].values), "averaging": float(ds.attrs.get("averaging_duration", np.nan))}


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    runs = [load(a) for a in args]
    ref = runs[0]
    rel = np.linspace(-6.0, 4.0, 401)
    print("| run | theta | Qs* | bed surface (d) | RMS dphi | RMS dv_p (m/s) | mean se v_p (m/s) |")
    print("|---|---|---|---|---|---|---|")
    for run in runs:
        a = {k: np.interp(rel + ref["surface"], ref["z"], ref[k]) for k in ("phi", "vx")}
        b = {k: np.interp(rel + run["surface"], run["z"], run[k]) for k in ("phi", "vx", "vx_se")}
        moving = (a["phi"] > 0.01) | (b["phi"] > 0.01)
        rms_phi = float(np.sqrt(np.mean((a["phi"] - b["phi"]) ** 2)))
        rms_vx = float(np.sqrt(np.mean((a["vx"] - b["vx"])[moving] ** 2)))
        print(f"| {run['label']} | {run['theta']:.4f} +- {run['theta_se']:.4f} | {run['qs']:.3f} +- {run['qs_se']:.3f} "
              f"| {run['surface']:.2f} | {rms_phi:.4f} | {rms_vx:.4f} | {float(np.mean(b['vx_se'][moving])):.4f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
