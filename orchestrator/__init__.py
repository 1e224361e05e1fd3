"""The railcosim master: scenarios, FMU slaves, coupling algorithms, observers, CLI."""
