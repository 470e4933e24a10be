"""Physical laws: small pure vectorised numpy functions used by every model (one place for each law)."""

from bedload.laws.dimensionless import (
    density_ratio_number,
    hindered_turbulent_drag,
    inertial_dry,
    inertial_turbulent,
    inertial_viscous,
    stokes_number,
)
from bedload.laws.drag import (
    PAPER_DRAG,
    DragLaw,
    drag_coefficient,
    drag_coupling_coefficient,
    drag_density,
    drag_force,
    drag_speed_product,
    particle_reynolds,
    settling_velocity,
)
from bedload.laws.rheology import JOP_CLASSICAL, PAPER_BEDLOAD, Rheology
from bedload.laws.transport import (
    einstein_number,
    meyer_peter_muller,
    shear_velocity,
    shields_number,
    suspension_number,
    transport_rate,
    wong_parker,
)

__all__ = [
    "DragLaw", "PAPER_DRAG", "drag_coefficient", "drag_coupling_coefficient", "drag_density", "drag_force",
    "drag_speed_product", "particle_reynolds", "settling_velocity",
    "Rheology", "PAPER_BEDLOAD", "JOP_CLASSICAL",
    "inertial_dry", "inertial_turbulent", "inertial_viscous", "stokes_number", "density_ratio_number",
    "hindered_turbulent_drag",
    "shields_number", "einstein_number", "transport_rate", "meyer_peter_muller", "wong_parker",
    "shear_velocity", "suspension_number",
]
