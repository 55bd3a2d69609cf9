"""FMU instances: FMPy's ``FMU2Slave`` with its variables and log, or the Python slave in-process."""
