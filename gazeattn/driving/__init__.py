"""Closed-loop evaluation in the synthetic world: the CoRL2017 suite, agents in the loop, scores, the runner."""

from gazeattn.driving.agents import Agent, BlindAgent, ExpertAgent
from gazeattn.driving.runner import run_episode, run_suite
from gazeattn.driving.scores import driving_score, infraction_penalty, summarise
from gazeattn.driving.suite import Condition, EpisodeSpec, Suite, corl2017_conditions

__all__ = [
    "Agent", "BlindAgent", "ExpertAgent", "run_episode", "run_suite", "driving_score", "infraction_penalty",
    "summarise", "Condition", "EpisodeSpec", "Suite", "corl2017_conditions",
]  # fmt: skip
