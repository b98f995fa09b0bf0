"""``python -m hydraulic_hop.optimize``: runs ``hydraulic_hop.tools.optimize``."""
from hydraulic_hop.tools.optimize import main

if __name__ == "__main__":
    main()
