"""Worker counts: what a config asks for, at most the cores this process may use."""

from __future__ import annotations

import os

import pytest

from gazeattn import workers


def test_loader_workers_are_capped_at_the_available_cores(monkeypatch):
    monkeypatch.setattr(workers, "available_cores", lambda: 2)
    assert [workers.loader_workers(n) for n in (0, 1, 2, 4, 16)] == [0, 1, 2, 2, 2]
    with pytest.raises(ValueError, match="num_workers: expected >= 0, got -1"):
        workers.loader_workers(-1)


def test_available_cores_is_the_affinity_mask():
    if hasattr(os, "sched_getaffinity"):
        assert workers.available_cores() == len(os.sched_getaffinity(0))
    assert workers.available_cores() >= 1


def test_huge_pages_are_asked_of_torch_unless_the_environment_says(monkeypatch):
    monkeypatch.delenv(workers.HUGE_PAGES_ENV, raising=False)
    workers.use_huge_pages()
    assert os.environ[workers.HUGE_PAGES_ENV] == "1"
    monkeypatch.setenv(workers.HUGE_PAGES_ENV, "0")  # a user who turned them off keeps them off
    workers.use_huge_pages()
    assert os.environ[workers.HUGE_PAGES_ENV] == "0"
