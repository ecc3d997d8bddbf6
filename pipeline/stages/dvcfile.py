"""A stage's entry in ``dvc.yaml``: its deps and outs (:class:`StageIO`, the only way a stage names a file) and the
params sections it tracks (:func:`missing_params`)."""
from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

from pipeline.config import safe_yaml
from pipeline.errors import ConfigError
from pipeline.params import sources

__all__ = ["DVC_FILE", "ROOT_DVC", "StageIO", "stage_io", "missing_params"]

DVC_FILE = "dvc.yaml"        # the one place a stage's inputs and outputs are declared
ROOT_DVC = Path(__file__).resolve().parents[2] / "dvc.yaml"


@functools.lru_cache(maxsize=4)
def _parsed(path: Path, mtime_ns: int, size: int) -> dict:
    return (safe_yaml(path.read_text()) or {}).get("stages", {})


def _stages(path: Path) -> dict:
    """dvc.yaml's stages, parsed once per process (per path and version of the file)."""
    st = path.stat()
    return _parsed(path, st.st_mtime_ns, st.st_size)


def _entry(stage: str) -> tuple[Path, dict]:
    path = Path(DVC_FILE) if Path(DVC_FILE).is_file() else ROOT_DVC
    entry = _stages(path.resolve()).get(stage)
    if entry is None:
        raise ConfigError(f"{path}: no stage {stage!r}")
    return path, entry


def missing_params(stage: str, sections: tuple[str, ...]) -> list[str]:
    """The params sections a stage loading ``sections`` reads that its dvc.yaml ``params`` do not track. A section
    listed whole brings the sections it takes values from (:func:`pipeline.params.sources`: ``vehicle`` for
    ``expert``); a section listed key by key (``features.window_s``) is the stage's own choice of keys."""
    listed = [str(p) for p in _entry(stage)[1].get("params") or ()]
    whole = [s for s in sections if s in listed]
    need = set(sections).union(*(sources(s) for s in whole))
    return sorted(s for s in need if s not in listed and not any(p.startswith(s + ".") for p in listed))


@dataclass(frozen=True)
class StageIO:
    """A stage's deps and outs (outs, metrics and plots) as ``dvc.yaml`` declares them. A stage names a file by
    a path suffix (``io.dep("demos/plans")``, ``io.out("REPORT.md")``) and gets the declared path, so
    paths are written once (in dvc.yaml) and a stage cannot read or write what its entry does not declare."""

    stage: str
    deps: tuple[str, ...]
    outs: tuple[str, ...]

    def _find(self, key: str, paths: tuple[str, ...], kind: str) -> Path:
        hits = [p for p in paths if p == key or p.endswith("/" + key)]
        if len(hits) != 1:
            what = "no" if not hits else f"{len(hits)} ({', '.join(hits)})"
            raise ConfigError(f"{DVC_FILE}: stage {self.stage!r} declares {what} {kind} matching {key!r}")
        return Path(hits[0])

    def dep(self, key: str) -> Path:
        return self._find(key, self.deps, "dep")

    def out(self, key: str) -> Path:
        return self._find(key, self.outs, "out")


def stage_io(stage: str) -> StageIO:
    """The ``dvc.yaml`` entry of ``stage`` (the working directory's dvc.yaml, else the repository's)."""
    _, entry = _entry(stage)

    def names(items):
        return tuple(i if isinstance(i, str) else next(iter(i)) for i in items or ())
    outs = names(entry.get("outs")) + names(entry.get("metrics")) + names(entry.get("plots"))
    return StageIO(stage, names(entry.get("deps")), outs)
