"""Track models (FMI-free) and their FMU adapters; all follow the wheel-rail interface contract."""
