"""TorchRL envs: ``make_env``, the batched engines and the Gymnasium adapter."""
