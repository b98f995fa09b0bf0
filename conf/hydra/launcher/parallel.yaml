# Hydra's joblib launcher with one job per core (each run trains on one torch thread).
defaults:
  - joblib

n_jobs: -1
