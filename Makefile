# `make demo` and `make test` each set up everything on a fresh machine with Python 3.11 and pip.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
OUT ?= demo-out

.PHONY: demo test lint bench clean-cache

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e '.[plot,dev,ml,dist]'
	touch $(STAMP)

demo: $(STAMP)
	mkdir -p $(OUT)
	$(VENV)/bin/spallsim reproduce paper --out $(OUT)/paper
	$(VENV)/bin/spallsim generate --preset quick --out $(OUT)/quick --overwrite
	$(VENV)/bin/spallsim inspect $(OUT)/quick
	for m in envelope cnn; do \
	  $(VENV)/bin/spallsim train --data $(OUT)/quick --model $$m --task detect --out $(OUT)/models/$$m-detect \
	    --overwrite --no-progress && \
	  $(VENV)/bin/spallsim evaluate --model $(OUT)/models/$$m-detect --data $(OUT)/quick \
	    --out $(OUT)/reports/$$m-test && \
	  $(VENV)/bin/spallsim evaluate --model $(OUT)/models/$$m-detect --real cwru --out $(OUT)/reports/$$m-cwru \
	  || exit 1; \
	done

lint: $(STAMP)
	$(VENV)/bin/ruff check spallsim tests bench scripts

test: $(STAMP) lint
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) bench/engine.py
	$(PY) bench/corpus.py

# numba caches each kernel keyed on its own file only: after editing equations.py, kernels in
# other modules that inline it would keep stale machine code.
clean-cache:
	find spallsim -name '*.nbi' -delete -o -name '*.nbc' -delete
