"""Wheel-rail interface FMU adapters over contact_model."""
