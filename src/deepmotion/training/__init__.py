"""Training: the train/test split, the loss, the training loop, checkpoints."""
