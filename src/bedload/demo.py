"""``bedload demo``: the main job end to end on the embedded demo case."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from rich.console import Console

from bedload.case import case_from_dict
from bedload.io.atomic import write_netcdf, write_text


def demo_case():
    """The embedded demo case (a copy of examples/cases/demo.toml shipped inside the package)."""
    import tomllib

    text = resources.files("bedload.data").joinpath("demo.toml").read_text()
    return case_from_dict(tomllib.loads(text), source="demo.toml")


def run_demo(out: Path, console: Console) -> dict[str, Path]:
    """Run every stage that exists on the demo case; returns the written files by name."""
    from bedload.fluid.clear_water import clear_water_profile
    from bedload.plots.profiles import plot_clear_water

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    case = demo_case()
    written = {"case": write_text(out / "case.toml", case.to_toml())}

    console.print("[bold]1/1[/bold] clear-water column of the demo case")
    ds = clear_water_profile(case)
    written["clear_water"] = write_netcdf(ds, out / "clear_water.nc")
    written["clear_water_plot"] = plot_clear_water(ds, out / "clear_water.png", case.d)
    console.print(f"    Shields number of the clear-water flow: {float(ds['shields']):.3f}")

    console.print("[bold]outputs[/bold]")
    for name, path in written.items():
        console.print(f"  {name:<18} {path}")
    return written
