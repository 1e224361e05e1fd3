"""The railway application on top of the generic FMI master: the paper study, its report and figures, the 3D scene and Foxglove layout, and the monolithic reference behind ``railcosim verify``."""
