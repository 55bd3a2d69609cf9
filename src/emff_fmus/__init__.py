"""The FMU adapters of the EMFF components: thin pythonfmu slaves over the physics core.

Each ``*_fmu`` module registers its parameters from the core's declarations
(:meth:`fmi_adapter.variables.VariableTable.parameters`) and its inputs and outputs from
:data:`formation.SIGNALS` (the one home of every connected variable), calls :mod:`orbit_plant`,
:mod:`emff_controller` or :mod:`dipole_allocator` and copies the results;
:mod:`controller_slave` is the controllers' common part. The generic FMI layer is :mod:`fmi_adapter`.
"""
