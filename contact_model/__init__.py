"""FMI-free contact mechanics: Hertz normal contact, rail irregularities, creep laws, Part I crack solver."""
