"""Test-wide settings."""

import torch

# Tiny models: one intra-op thread is faster than two, and far faster when the cores are shared
# (OpenMP threads spin while waiting for each other).
torch.set_num_threads(1)
