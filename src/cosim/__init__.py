"""A generic fixed-step co-simulation core for FMI 2.0 co-simulation FMUs in SSP 1.0 systems:
SSP reading and writing (:mod:`.ssp`), FMU instances (:mod:`.fmi`), the master's stepping
(:mod:`.algorithm`), recording and progress (:mod:`.observer`). It knows no EMFF model or role."""
