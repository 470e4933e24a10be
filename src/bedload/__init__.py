"""bedload: turbulent bedload sediment transport from the grain scale up.

Parts (see docs/architecture.md):

- :mod:`bedload.case`      validated case files (TOML) and their derived numbers
- :mod:`bedload.laws`      small pure physical laws shared by every model
- :mod:`bedload.fluid`     the 1D volume-averaged turbulent fluid column
- :mod:`bedload.dem`       the discrete-element engine (NVIDIA Warp kernels, CPU and CUDA)
- :mod:`bedload.twophase`  the 1D Euler-Euler model with the mu(I) rheology

All quantities are SI inside the package.
"""

__version__ = "0.1.0"
