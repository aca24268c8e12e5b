"""LightningModules: the saliency and agent tasks; configs can name them by their short names."""

from gazeattn.tasks.agent import AgentTask
from gazeattn.tasks.base import BaseTask
from gazeattn.tasks.predict_attention import AttentionPredictor
from gazeattn.tasks.saliency import SaliencyTask

__all__ = ["AgentTask", "AttentionPredictor", "BaseTask", "SaliencyTask"]
