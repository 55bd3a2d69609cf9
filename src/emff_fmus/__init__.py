"""The FMU adapters of the EMFF components: thin pythonfmu slaves over the physics core.

Each ``*_fmu`` module registers its variables, calls :mod:`orbit_plant`, :mod:`emff_controller` or
:mod:`dipole_allocator` and copies the results; :mod:`formation` holds the variables the
plant and the controllers share. The generic FMI layer is :mod:`fmi_adapter`.
"""
