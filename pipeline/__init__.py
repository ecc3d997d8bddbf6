"""Flying by Inference: expert-guided active-inference world models for adaptive UAV swarms."""
from pipeline.kernel_cache import drop_stale_kernel_caches

drop_stale_kernel_caches()
