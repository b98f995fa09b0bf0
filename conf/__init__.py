# Hydra configs, shipped inside the package as hydraulic_hop.conf (pyproject.toml).
