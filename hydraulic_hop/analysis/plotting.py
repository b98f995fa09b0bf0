"""What every figure of the report shares: the resolution and a display-free pyplot.

Kept apart from the figures themselves (pogo_figures, leg_report, goal_report) and importing
nothing of the analysis package, so that any of them can use it without an import circle.
"""

DPI = 120


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt
