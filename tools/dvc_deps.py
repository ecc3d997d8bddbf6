"""The code deps of every dvc.yaml stage, from the stage module's import closure inside ``pipeline/``.

A stage lists a package folder (``pipeline/inference``) when its closure holds at least half of that package's
modules, else the modules it imports one by one — so the report stage reads as the packages it is made of, while
the expensive expert stage does not re-solve its missions because a report module's wording changed. Top-level
modules (``pipeline/io.py``) and the stage's own files (``pipeline/stages/<name>.py``, ``common.py``) are always
files. Data deps keep their place and order, before the code.

    .venv/bin/python -m tools.dvc_deps           # rewrite dvc.yaml's code deps
    .venv/bin/python -m tools.dvc_deps --check   # exit 1 when dvc.yaml differs from what it would write
"""
from __future__ import annotations

import argparse
import ast
import re
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
DVC_YAML = ROOT / "dvc.yaml"


def closure(module: str, root: Path = ROOT) -> set[str]:
    """Every file of the ``pipeline`` package that ``module`` imports, directly or not (package ``__init__`` files
    included, imports inside functions too), as repository-relative posix paths."""

    def file_of(mod):
        p = root.joinpath(*mod.split("."))
        if p.with_suffix(".py").is_file():
            return p.with_suffix(".py")
        return p / "__init__.py" if (p / "__init__.py").is_file() else None

    seen: dict[str, Path] = {}
    todo = [module]
    while todo:
        parts = todo.pop().split(".")
        for i in range(1, len(parts) + 1):
            mod = ".".join(parts[:i])
            f = file_of(mod)
            if f is None or mod in seen:
                continue
            seen[mod] = f
            pkg = mod.split(".") if f.name == "__init__.py" else mod.split(".")[:-1]
            for node in ast.walk(ast.parse(f.read_text())):
                if isinstance(node, ast.Import):
                    todo += [a.name for a in node.names if a.name.startswith("pipeline")]
                elif isinstance(node, ast.ImportFrom):
                    base = ".".join(pkg[: len(pkg) - node.level + 1] + ([node.module] if node.module else [])) \
                        if node.level else node.module
                    if base and base.startswith("pipeline"):
                        todo += [base] + [f"{base}.{a.name}" for a in node.names]
    return {f.relative_to(root).as_posix() for f in seen.values()}


def code_deps(module: str, root: Path = ROOT) -> list[str]:
    """The stage's code deps under the folder rule of the module docstring, sorted."""
    files = closure(module, root)
    out: set[str] = set()
    by_pkg: dict[str, list[str]] = {}
    for f in files:
        parts = f.split("/")
        if len(parts) == 2 or parts[1] == "stages":
            out.add(f)
        else:
            by_pkg.setdefault("/".join(parts[:2]), []).append(f)
    for pkg, used in by_pkg.items():
        n = sum(1 for p in (root / pkg).rglob("*.py") if "__pycache__" not in p.parts)
        out.update([pkg] if 2 * len(used) >= n else used)
    return sorted(out)


def stage_module(stage: dict) -> str:
    m = re.search(r"-m (\S+)", stage["cmd"])
    if not m:
        raise ValueError(f"dvc.yaml: stage cmd {stage['cmd']!r} does not run a module")
    return m.group(1)


def is_code(dep: str) -> bool:
    return dep.split("/")[0] == "pipeline"


def rewritten(spec: dict, root: Path = ROOT) -> dict:
    out = {**spec, "stages": {}}
    for name, st in spec["stages"].items():
        data = [d for d in st["deps"] if not is_code(str(d))]
        out["stages"][name] = {**st, "deps": data + code_deps(stage_module(st), root)}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args(argv)
    spec = yaml.safe_load(DVC_YAML.read_text())
    text = yaml.safe_dump(rewritten(spec), sort_keys=False, width=120)
    if args.check:
        if text != DVC_YAML.read_text():
            print("dvc.yaml: code deps differ from `python -m tools.dvc_deps`; run it", file=sys.stderr)
            return 1
        return 0
    DVC_YAML.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
