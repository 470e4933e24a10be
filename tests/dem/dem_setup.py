"""Shared set-up of the DEM verification tests."""

from bedload.dem import DemParams

D = 1e-3  # grain diameter used by the verification cases (m)
RHO = 2500.0  # grain density (kg/m^3)


def params(**changes) -> DemParams:
    """Verification parameters: d = 1 mm, e_n = 0.5, mu_p = 0.4, no gravity, a 10 d x 10 d cell."""
    values = dict(
        diameter=D,
        density=RHO,
        restitution=0.5,
        friction=0.4,
        stiffness_n=1e3,
        time_step=None,
        gravity=(0.0, 0.0, 0.0),
        cell_x=10 * D,
        cell_y=10 * D,
    )
    values.update(changes)
    return DemParams(**values)


