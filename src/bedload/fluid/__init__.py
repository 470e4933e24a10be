"""The 1D volume-averaged turbulent fluid column shared by the EL and EE models."""

from bedload.fluid.column import ColumnState, FluidColumn, mixing_length

__all__ = ["FluidColumn", "ColumnState", "mixing_length"]
