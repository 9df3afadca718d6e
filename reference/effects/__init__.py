"""Physical effects, one module per effect, named after its source. ``EFFECTS`` maps the case-file
``type`` (snake_case) to the class."""

from .artificial_viscosity_monaghan1992 import ArtificialViscosityMonaghan1992
from .base import Effect
from .gravity import Gravity
from .heat_conduction_cleary1999 import HeatConductionCleary1999
from .particle_shifting_sun2017 import ParticleShiftingSun2017
from .prescribed_flow import PrescribedFlow
from .pressure_monaghan1992 import PressureMonaghan1992
from .pressure_mueller2003 import PressureMueller2003
from .skeletal_control import SkeletalControl
from .surface_tension_mueller2003 import SurfaceTensionMueller2003
from .velocity_damping import VelocityDamping
from .viscosity_morris1997 import ViscosityMorris1997
from .viscosity_mueller2003 import ViscosityMueller2003

EFFECTS: dict[str, type[Effect]] = {
    cls.name: cls
    for cls in (
        Gravity,
        PressureMueller2003,
        PressureMonaghan1992,
        ViscosityMueller2003,
        ViscosityMorris1997,
        ArtificialViscosityMonaghan1992,
        SurfaceTensionMueller2003,
        VelocityDamping,
        SkeletalControl,
        ParticleShiftingSun2017,
        HeatConductionCleary1999,
        PrescribedFlow,
    )
}

__all__ = ["EFFECTS", "Effect"]
