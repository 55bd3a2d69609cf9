"""EMFF controllers: the paper's null-space kinematics law (:mod:`kinematics`), the conventional
comparison law (:mod:`conventional`) and the chief's momentum unloading (:mod:`unloading`).
Plain numpy on top of :mod:`orbit_plant`; the FMU adapters are in :mod:`emff_fmus`."""
