"""Flying by Inference: expert-guided active-inference world models for adaptive UAV swarms."""
