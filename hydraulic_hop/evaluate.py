"""``python -m hydraulic_hop.evaluate``: runs ``hydraulic_hop.learn.evaluate``."""
import sys

from hydraulic_hop.learn.evaluate import main

if __name__ == "__main__":
    sys.exit(main())
