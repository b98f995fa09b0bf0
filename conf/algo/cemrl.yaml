# CEM-RL (Pourchot and Sigaud 2019), unguided: a population of env.num_envs (10) actors, one per
# simulation, searched by separable CMA-ES, 5 of them also stepped by TD3's shared critic each
# generation; the search's mean is the run's actor (config/population.py). The TD3 parts
# (critic, losses, buffer, learning rates, updates per frame, exploration) are the default
# recipe's. python -m hydraulic_hop.train algo=cemrl [algo.population.gradient_actors=5]
name: cemrl
