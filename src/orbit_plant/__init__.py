"""Orbit plant: the project's one home for the EMFF physics (numpy and numba, no FMI imports).

Modules: :mod:`attitude` (MRP kinematics), :mod:`electromagnetics` (far-field dipoles: the force
law), :mod:`coils` (the near-field coil model), :mod:`environment` (orbit, gravity gradient, geomagnetic
field; :mod:`igrf` its IGRF option), :mod:`dynamics` (equations
of motion, integrator, momentum), :mod:`parameters` (the plant's parameters), :mod:`formation`
(the paper's satellites and formations), :mod:`formation_generators` (rings, lattices, clouds of n
satellites), :mod:`errors` (satellites too close for the force model).
Each module holds the compiled loops of its equations; the model errors, parameter declarations
and numba set-up they build on are :mod:`modelbase`'s.
The FMU adapter is :mod:`emff_fmus.orbit_plant_fmu`.
"""
