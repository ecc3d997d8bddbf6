"""DVC stages: each module is a recipe run by `python -m pipeline.stages.<name>` (see dvc.yaml)."""
