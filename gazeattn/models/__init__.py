"""Plain nn.Modules: the gaze models and the driving agents; configs can name them by their short names."""

from gazeattn.models.cil import CIL, DualBranchCIL
from gazeattn.models.deepgaze import DeepGaze
from gazeattn.models.dreyeve import IntentionBranched, MultiBranch, SaliencyBranch
from gazeattn.models.gaze_agents import AGILCIL, CGLCIL, GABRILCIL, GMDCIL, GRILCIL, ViSaRLCIL
from gazeattn.models.gaze_model import GazeModel
from gazeattn.models.mean_map import MeanMap
from gazeattn.models.mlnet import MLNet
from gazeattn.models.rmdn import RMDN

__all__ = ["AGILCIL", "CGLCIL", "CIL", "GABRILCIL", "GMDCIL", "GRILCIL", "RMDN", "DeepGaze", "DualBranchCIL",
           "GazeModel", "IntentionBranched", "MLNet", "MeanMap", "MultiBranch", "SaliencyBranch", "ViSaRLCIL"]
