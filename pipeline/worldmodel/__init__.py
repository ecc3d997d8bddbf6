"""World model: Mission/Route/Motion dictionaries, smoothed reference distributions, transitions."""
from pipeline.worldmodel.config import WorldModelConfig
from pipeline.worldmodel.demos import Demonstrations, symbolise
from pipeline.worldmodel.metrics import coverage, headline, summary
from pipeline.worldmodel.model import LEVELS, NOVELTY, NOVELTY_ID, PAIRS, PARENT, WorldModel

__all__ = ["WorldModel", "WorldModelConfig", "Demonstrations", "symbolise", "summary", "LEVELS", "PAIRS",
           "PARENT", "NOVELTY", "NOVELTY_ID", "coverage", "headline"]
