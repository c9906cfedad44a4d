"""ODIN's documented physical parameters (models/README.md derives each one).

These are the numbers the physics tests hold the MJCF to: the model file carries the physics,
this module states what it should be, and tests/test_physics.py checks the one against the
other with closed forms. SI units.
"""

import math

WATER_DENSITY = 1000.0  #: kg/m^3, fresh-water pool (assumption)
GRAVITY = 9.81  #: m/s^2
HULL_RADIUS = 0.3  #: m (assumption from ODIN's published ~0.6 m diameter)
HULL_VOLUME = 4.0 / 3.0 * math.pi * HULL_RADIUS**3  #: m^3, displaced volume
MASS = WATER_DENSITY * HULL_VOLUME  #: kg: trimmed neutral, net buoyancy 0
BUOYANCY = WATER_DENSITY * HULL_VOLUME * GRAVITY  #: N
ADDED_MASS = 0.5 * WATER_DENSITY * HULL_VOLUME  #: kg, potential flow for a sphere
BG = 0.05  #: m, centre of buoyancy above centre of gravity (assumption)
INERTIA_CG = 0.4 * MASS * HULL_RADIUS**2  #: kg m^2 about the CG (uniform sphere, assumption)
DRAG_LINEAR = 5.0  #: N s/m along the relative velocity (assumption: skin friction, appendages)
#: Effective Cd of the hull with its eight thruster pods, band, camera housing and transducers,
#: on the hull's frontal area pi R^2 (assumption, calibrated: with the thrust limits below, full
#: surge thrust gives ODIN's top speed, the paper's 1/3 m/s, plus a 12 % control margin; a bare
#: smooth sphere at Re ~ 2e5 has 0.47; models/README.md step 7).
DRAG_COEFFICIENT = 0.9
DRAG_QUADRATIC = 0.5 * WATER_DENSITY * DRAG_COEFFICIENT * math.pi * HULL_RADIUS**2  #: N s^2/m^2
#: Pa s: the effective `option viscosity` whose Stokes term 6 pi mu R gives DRAG_LINEAR on the
#: hull (MuJoCo's ellipsoid fluid model; not water's 1e-3 Pa s: an assumption standing for the
#: linear part of the drag).
EFFECTIVE_VISCOSITY = DRAG_LINEAR / (6.0 * math.pi * HULL_RADIUS)
#: The hull's `fluidcoef`: blunt drag Cd/2 (the model's quadratic drag is rho A_proj blunt |v| v),
#: slender and angular drag 0, Kutta lift 0 (zero for a sphere anyway) and Magnus 0.5, which
#: cancels the added-mass velocity cross-term rho (V/2) (v x w) of the model (README step 7).
HULL_FLUIDCOEF = (DRAG_COEFFICIENT / 2.0, 0.0, 0.0, 0.0, 0.5)
ROTATIONAL_DRAG_LINEAR = 2.0  #: N m s/rad about any axis (assumption)
ROTATIONAL_DRAG_QUADRATIC = 4.0  #: N m s^2/rad^2 about each ball-joint axis (assumption)
#: N m s/rad: the part of ROTATIONAL_DRAG_LINEAR the fluid model's viscosity gives, mu pi (2R)^3;
#: the ball joint's damping carries the rest.
ROTATIONAL_DRAG_VISCOUS = EFFECTIVE_VISCOSITY * math.pi * (2.0 * HULL_RADIUS) ** 3
THRUST_FORWARD_MAX = 9.0  #: N per thruster along its site's +z (assumption, README step 5)
#: N per thruster backwards (assumption: a propeller thruster gives ~30 % more thrust forwards
#: than in reverse, as a commercial one is documented to; README step 5).
THRUST_REVERSE_MAX = 7.0
#: N: the thrusters' dead band. A command c (in newtons of thrust) gives none while
#: |c| <= this, and c - sign(c) x this beyond: below a threshold the motor does not turn
#: against the static friction of motor, seal and propeller, and its thrust then rises from
#: zero (assumption, 3.3 % of the forward limit; README step 5). Not in the MJCF: the physics
#: layer applies it.
THRUST_DEAD_BAND = 0.3
THRUST_TAU = 0.1  #: s, first-order thrust lag (assumption)
MAX_SPEED = 0.2 / 0.6  #: m/s: the paper, 0.2 m/s is 60 % of ODIN's maximum velocity
#: s: the behaviors' sample time (section V): one percept, one decision and one environment step
#: a period. The one definition: the mission's ``MissionConfig.period_s``, the soak, the
#: reacquisition behavior and the perception's default step take it from here.
BEHAVIOR_PERIOD_S = 1.0


#: Largest pure surge (or sway) force: two horizontal thrusters push forwards and two backwards
#: at 45 deg (cancelling sway and yaw), so the reverse limit sets it: 4 x 7 N x cos 45 deg.
SURGE_FORCE_MAX = 4.0 * THRUST_REVERSE_MAX * math.cos(math.pi / 4)
HEAVE_UP_FORCE_MAX = 4.0 * THRUST_FORWARD_MAX  #: N: the vertical thrusters push up forwards
HEAVE_DOWN_FORCE_MAX = 4.0 * THRUST_REVERSE_MAX  #: N


def terminal_speed(force: float) -> float:
    """Steady speed (m/s) under a constant force (N) against a*v + b*v^2 drag."""
    a, b = DRAG_LINEAR, DRAG_QUADRATIC
    return (-a + math.sqrt(a * a + 4.0 * b * abs(force))) / (2.0 * b) * math.copysign(1, force)
