# Scalars through TorchRL's wandb logger (needs: pip install wandb); episodes still go to the .rrd.
kind: wandb
