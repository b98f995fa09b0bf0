"""Reading finished runs: the sweep report (``python -m hydraulic_hop.report``) with its
statistics and figures, and the probes of a trained pogo agent (landscape, value_lag)."""
