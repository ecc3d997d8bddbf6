"""numpy's and OpenBLAS's CPU dispatch are pinned below AVX-512 in every process that imports pipeline first."""
from __future__ import annotations

import json
import os
import subprocess
import sys

from pipeline.dispatch import PINNED, pin_cpu_dispatch


def test_pinning_fills_only_what_the_environment_leaves_unset():
    env = {"OPENBLAS_CORETYPE": "SkylakeX"}
    pin_cpu_dispatch(env)
    assert env == {"OPENBLAS_CORETYPE": "SkylakeX", "NPY_DISABLE_CPU_FEATURES": PINNED["NPY_DISABLE_CPU_FEATURES"]}


def test_a_process_importing_pipeline_first_runs_numpy_without_avx512_loops():
    """What a stage process sees (``python -m pipeline.stages.…`` imports the package before numpy). On a CPU with
    AVX-512 this is the check that the pinning took effect; on one without, numpy has none to begin with."""
    keys = sorted(PINNED)
    code = ("import os, json, pipeline, numpy\n"
            "from pipeline.dispatch import numpy_uses_avx512\n"
            f"print(json.dumps({{'avx512': numpy_uses_avx512(), 'env': {{k: os.environ.get(k) for k in {keys!r}}}}}))")
    env = {k: v for k, v in os.environ.items() if k not in PINNED}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got == {"avx512": False, "env": PINNED}
