"""Part I quasi-static cracked-rail contact solver (plane strain, FMI-free).

A wheel-sized elastic cylinder rolls over a rectangular prism (the rail head) with an oblique
surface-breaking crack. The package computes the wheel dip Δz(x) (relative to the same model with the
crack faces tied) and the crack-tip stress intensity factors K_I(x), K_II(x).

Modules, one concept each: :mod:`.config` (TOML parameters), :mod:`.geometry` (gmsh meshes, crack
seam), :mod:`.fe` (P2 plane-strain stiffness and compliance matrices), :mod:`.wheel` (rim compliance
kernel of the FE wheel), :mod:`.contact` (frictional contact solver), :mod:`.sif` (stress intensity
factors), :mod:`.rolling` (model set-up and rolling history), :mod:`.outputs` (CSV/NPZ/plots),
:mod:`.cli` (``railcosim crack``). SI units throughout: m, N/m (per unit thickness), Pa.
"""
