"""One vehicle: state, models, observer, inner-loop control, trim.

Everything inside is SI and radians; x north, y east, h up (the paper's frame).
Feet, pounds and degrees appear only at the JSBSim boundary (``aircraft.jsbsim_fdm``)
and in human-facing output, through :mod:`aircraft.units`.
"""
