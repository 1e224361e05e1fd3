"""Irregularity of one rail from flat FMU/scenario parameters (kind, file, shape values)."""
from __future__ import annotations

from contact_model.irregularity import Irregularity, cosine_dip, no_irregularity, profile_from_file

IRREGULARITY_KINDS = ("none", "cosine", "file")
PLACEMENTS = ("deepest", "shift")


def irregularity_parameters(rail: str) -> dict[str, float | str]:
    """Default parameters of the irregularity of ``rail`` ('right' or 'left'): an even rail.

    kind: none | cosine | file. position_m: centre of a cosine dip; for a file, the x of its
    deepest point (placement = deepest) or the shift added to its x column (placement = shift).
    """
    prefix = f"irregularity.{rail}."
    return {prefix + "kind": "none", prefix + "file": "", prefix + "depth_m": 0.0, prefix + "length_m": 0.05,
            prefix + "position_m": 0.0, prefix + "placement": "deepest"}


def irregularity_from_parameters(params: dict, rail: str) -> Irregularity:
    """Build the irregularity of ``rail`` from parameters named as in irregularity_parameters."""
    prefix = f"irregularity.{rail}."
    kind = params[prefix + "kind"]
    position = float(params[prefix + "position_m"])
    if kind == "none":
        return no_irregularity()
    if kind == "cosine":
        return cosine_dip(float(params[prefix + "depth_m"]), float(params[prefix + "length_m"]), position)
    if kind == "file":
        placement = params[prefix + "placement"]
        if placement not in PLACEMENTS:
            raise ValueError(f"parameter {prefix}placement must be one of {PLACEMENTS}, got {placement!r}")
        if placement == "deepest":
            return profile_from_file(params[prefix + "file"], place_deepest_at=position)
        return profile_from_file(params[prefix + "file"], shift=position)
    raise ValueError(f"parameter {prefix}kind must be one of {IRREGULARITY_KINDS}, got {kind!r}")
