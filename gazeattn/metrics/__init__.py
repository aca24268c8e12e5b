"""Saliency and control metrics (torchmetrics)."""
