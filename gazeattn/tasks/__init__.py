"""LightningModules: the saliency and agent tasks."""
