"""Orbit plant: the project's one home for the EMFF physics (plain numpy, no FMI imports).

Modules: :mod:`attitude` (MRP kinematics), :mod:`electromagnetics` (far-field dipoles),
:mod:`environment` (orbit, gravity gradient, geomagnetic field), :mod:`dynamics` (equations of
motion, integrator, momentum), :mod:`formation` (the paper's satellites and formations).
The FMU adapter is :mod:`emff_fmus.orbit_plant_fmu`.
"""
