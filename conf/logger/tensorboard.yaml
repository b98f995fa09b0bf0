# Scalars through TorchRL's tensorboard logger (needs: pip install tensorboard); episodes still go to the .rrd.
kind: tensorboard
