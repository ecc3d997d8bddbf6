# Flying by Inference — the two commands: `make repro` and `make test`.
PY       ?= python3
VENV     ?= .venv
BIN      := $(VENV)/bin
STAMP    := $(VENV)/.installed
SMOKEDIR ?= .smoke

.PHONY: repro test smoke bench venv report clean-smoke clean-numba
TEMPLATE := .dvc/plots_template.html

venv: $(STAMP) $(TEMPLATE)

# `dvc plots show` / `dvc plots diff` render offline: .dvc/config points them at this template, which inlines the
# Vega bundle of the vl-convert-python package (no CDN)
$(TEMPLATE): $(STAMP) pipeline/reports/vega.py
	$(BIN)/python -m pipeline.reports.vega $(TEMPLATE)

# constraints.txt pins the exact versions that produced dvc.lock: a fresh machine reproduces it byte for byte
$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -c constraints.txt -e '.[dev]'
	touch $(STAMP)

## the whole pipeline on the default (paper-scale) parameters
repro: $(STAMP) $(TEMPLATE)
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/dvc repro

## the linter, then the test suite (unit + e2e on the smoke profile)
test: $(STAMP) $(TEMPLATE)
	$(BIN)/ruff check .
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/python -m pytest

## the whole graph on the smoke profile, in a throw-away copy ($(SMOKEDIR)/) of the repository
smoke: $(STAMP) $(TEMPLATE)
	rm -rf $(SMOKEDIR) && mkdir -p $(SMOKEDIR)
	git ls-files -z --cached --others --exclude-standard | xargs -0 -I{} cp --parents {} $(SMOKEDIR)/
	cp -r .git .dvc $(SMOKEDIR)/
	cd $(SMOKEDIR) && PATH="$(abspath $(BIN)):$$PATH" python -m pipeline.stages.profile params-smoke.yaml \
	  && PATH="$(abspath $(BIN)):$$PATH" dvc repro

## side-by-side benchmarks against anchors (prints ratios); builds the default pipeline first
bench: $(STAMP)
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/dvc repro   # the benchmarks read the demonstrations, features and world model
	rc=0; for b in benchmarks/bench_*.py; do echo "== $$b"; PATH="$(abspath $(BIN)):$$PATH" $(BIN)/python $$b || rc=1; done; \
	  exit $$rc   # every benchmark runs; the exit status says whether one missed its target

## rebuild what changed, then print where the results page is and open it in the browser
report: $(STAMP) $(TEMPLATE)
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/dvc repro
	$(BIN)/flyinf report --open

clean-smoke:
	rm -rf $(SMOKEDIR)

## drop numba's on-disk kernel caches (needed after editing a kernel called from another module)
clean-numba:
	find pipeline -name '*.nbi' -delete -o -name '*.nbc' -delete
