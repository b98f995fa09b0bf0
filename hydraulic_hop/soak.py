"""``python -m hydraulic_hop.soak``: runs ``hydraulic_hop.tools.soak``."""
from hydraulic_hop.tools.soak import main

if __name__ == "__main__":
    main()
