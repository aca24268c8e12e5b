"""Test-wide settings, and the order `make test` hands the tests to its two xdist workers."""

import torch

# Tiny models: one intra-op thread is faster than two, and far faster when the cores are shared
# (OpenMP threads spin while waiting for each other).
torch.set_num_threads(1)

# The end-to-end tests (minutes, several processes each) go first, longest first, so that the many short tests
# fill the other worker meanwhile instead of leaving one long test to run alone at the end.
LONGEST_FIRST = ("test_kill_anywhere.py", "test_paper_pipeline.py", "test_parallel_pipeline.py", "test_study.py", "test_ddp.py",
                 "test_resume.py", "test_infractions.py")


def pytest_collection_modifyitems(config, items):
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(LONGEST_FIRST)))
