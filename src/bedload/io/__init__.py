"""Input/output: atomic writes, netCDF datasets, checkpoints, VTK."""

from bedload.io.atomic import atomic_path, save_figure, write_netcdf, write_text

__all__ = ["atomic_path", "write_text", "write_netcdf", "save_figure"]
