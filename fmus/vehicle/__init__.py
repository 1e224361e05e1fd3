"""Vehicle models (FMI-free) and their FMU adapters."""
