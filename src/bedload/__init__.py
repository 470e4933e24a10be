"""bedload: turbulent bedload sediment transport from the grain scale up.

The Python API (docs/python-api.md)::

    import bedload
    case = bedload.load_case("examples/cases/demo.toml", **{"channel.water_depth": 10})
    profiles, timeseries = bedload.run(case)          # coupled DEM-fluid run, xarray Datasets with units
    analysis = bedload.analyze((profiles, timeseries))
    sweep = bedload.twophase.sweep(case, [0.1, 0.2, 0.4])

Public names: ``load_case``, ``clear_water``, ``run``, ``RunResult``, ``CoupledSimulation``, ``Operation``,
``Periodic``, ``analyze``, ``fit``, ``run_campaign``, ``Case``, the errors ``InputError``,
``ConvergenceError``, ``SimulationError``, and the modules ``twophase`` (``solve``, ``sweep``), ``campaign``,
``rheology``. They are imported on first use, so ``import bedload`` stays fast.

Parts (see docs/architecture.md):

- :mod:`bedload.api`       the public Python API (re-exported here)
- :mod:`bedload.case`      validated case files (TOML) and their derived numbers
- :mod:`bedload.laws`      small pure physical laws shared by every model
- :mod:`bedload.fluid`     the 1D volume-averaged turbulent fluid column
- :mod:`bedload.dem`       the discrete-element engine (NVIDIA Warp kernels, CPU and CUDA)
- :mod:`bedload.twophase`  the 1D Euler-Euler model with the mu(I) rheology

All quantities are SI inside the package.
"""

__version__ = "0.1.0"

_API = ("load_case", "clear_water", "run", "RunResult", "CoupledSimulation", "Operation", "Periodic", "analyze",
        "fit", "run_campaign")
_ELSEWHERE = {"Case": "bedload.case", "InputError": "bedload.errors", "ConvergenceError": "bedload.errors",
              "SimulationError": "bedload.errors"}
_MODULES = ("api", "case", "campaign", "coarse", "coupling", "dem", "errors", "fluid", "io", "laws", "plots",
            "rheology", "twophase", "units")

__all__ = ["__version__", *_API, *_ELSEWHERE, "twophase"]


def __getattr__(name):
    import importlib

    if name in _API:
        value = getattr(importlib.import_module("bedload.api"), name)
    elif name in _ELSEWHERE:
        value = getattr(importlib.import_module(_ELSEWHERE[name]), name)
    elif name in _MODULES:
        value = importlib.import_module(f"bedload.{name}")
    else:
        raise AttributeError(f"module 'bedload' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_API) | set(_ELSEWHERE) | set(_MODULES))
