# The default recipe: TD3 as hydraulic_hop/config/algo.py's AlgoConfig defaults (the pogo's,
# sized to finish in a few minutes on a 2-core CPU). Paper B's exact settings: algo=td3_paper_b.
