"""bedload.twophase: the steady uniform Euler-Euler (two-phase continuum) model with the mu(I) rheology.

See docs/twophase.md. Main entry points::

    from bedload.twophase import solve, water_depth_for_shields, sweep, write_sweep, write_profiles
"""

from bedload.twophase.api import (
    parse_shields_range,
    plot_sweep,
    reference_data,
    run_command,
    solution_dataset,
    sweep,
    water_depth_for_shields,
    write_profiles,
    write_sweep,
)
from bedload.twophase.model import TwoPhaseSolution, default_cells, domain_height, solve

__all__ = ["run_command", "solve", "TwoPhaseSolution", "water_depth_for_shields", "sweep", "write_sweep", "write_profiles",
           "solution_dataset", "plot_sweep", "parse_shields_range", "reference_data", "default_cells",
           "domain_height"]
