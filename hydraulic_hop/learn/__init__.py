"""TD3 agent, the training loop, evaluation, rollouts, checkpoints and the scripted jump."""
