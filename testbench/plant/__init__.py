"""Plants: the BARC equations in Python (`barc`, the independent reference) and FMU plants through fmpy (`fmu`)."""
