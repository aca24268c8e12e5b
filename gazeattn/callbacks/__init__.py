"""Lightning callbacks: the attention-map writer, image logging, test examples (short names in configs)."""

from gazeattn.callbacks.attention_writer import AttentionWriter
from gazeattn.callbacks.saliency_images import SaliencyImages
from gazeattn.callbacks.test_examples import SaliencyTestExamples

__all__ = ["AttentionWriter", "SaliencyImages", "SaliencyTestExamples"]
