"""``python -m hydraulic_hop.report``: runs ``hydraulic_hop.analysis.report``."""
import sys

from hydraulic_hop.analysis.report import main

if __name__ == "__main__":
    sys.exit(main())
