# PGA-MAP-Elites (Nilsson and Cully 2021), unguided: env.num_envs (10) actors a generation, one
# per simulation, from a MAP-Elites archive over the take-off step and the spring's
# compressions before it (the ribs package); 5 are elites stepped by TD3's shared critic, 5
# elites varied by the iso-line operator; the best elite is the run's actor
# (config/population.py, learn/actor_search.py). The TD3 parts are the default recipe's.
# python -m hydraulic_hop.train algo=pga_me [algo.population.takeoff_bins=20]
name: pga_me
population:
  explore: false  # an archive entry is its actor's own episode, not a noisy one
