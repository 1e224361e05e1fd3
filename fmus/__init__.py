"""railcosim FMUs: FMI-free models with thin pythonfmu adapters, and the build pipeline (fmus.build)."""
