"""``python -m hydraulic_hop.train``: runs ``hydraulic_hop.learn.train``."""
from hydraulic_hop.learn.train import main

if __name__ == "__main__":
    main()
