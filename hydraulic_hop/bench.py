"""``python -m hydraulic_hop.bench``: runs ``hydraulic_hop.tools.bench``."""
import sys

from hydraulic_hop.tools.bench import main

if __name__ == "__main__":
    main(sys.argv[1:])
