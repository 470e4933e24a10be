"""The 1D volume-averaged turbulent fluid column shared by the EL and EE models, and the clear-water
column of a case (``bedload.clear_water``)."""

from bedload.fluid.clear_water import clear_water, clear_water_profile
from bedload.fluid.column import ColumnState, FluidColumn, mixing_length

__all__ = ["FluidColumn", "ColumnState", "mixing_length", "clear_water", "clear_water_profile"]
