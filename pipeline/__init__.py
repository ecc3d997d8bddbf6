"""Flying by Inference: expert-guided active-inference world models for adaptive UAV swarms."""
from pipeline.dispatch import pin_cpu_dispatch
from pipeline.kernel_cache import drop_stale_kernel_caches

pin_cpu_dispatch()          # first: before anything imports numpy
drop_stale_kernel_caches()
