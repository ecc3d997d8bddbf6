"""DVC stages: each module is a recipe run by `python -m pipeline.stages.<name>` (see dvc.yaml).

A process started that way hands itself to a warm server when one runs (:mod:`pipeline.stages.warm`)."""
from pipeline.stages.warm import hand_over

hand_over()
