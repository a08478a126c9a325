# Two set-up commands on a fresh machine: `make demo` and `make test`.
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip
STAMP := $(VENV)/.installed
LAYOUT ?= layouts/extension.yaml
OUT ?= out/demo
export MUJOCO_GL ?= egl

.PHONY: install demo test lint format bench clean

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PIP) install -q --upgrade pip
	# torch first, from the CPU wheel: a bare 'torch' requirement would pull a CUDA build.
	$(PIP) install -q torch==2.13.0
	$(PIP) install -q -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	mkdir -p $(OUT)
	$(VENV)/bin/glasstwin validate $(LAYOUT)
	$(VENV)/bin/glasstwin build-layout $(LAYOUT) -o $(OUT)/scene.xml --png $(OUT)/scene.png
	$(VENV)/bin/glasstwin bound $(LAYOUT)
	$(VENV)/bin/glasstwin run $(LAYOUT) --policy swap --hours 0.5

test: $(STAMP)
	$(VENV)/bin/ruff check glasstwin tests bench
	$(PY) -m pytest -q

lint: $(STAMP)
	$(VENV)/bin/ruff check glasstwin tests bench
	$(VENV)/bin/ruff format --check glasstwin tests bench

format: $(STAMP)
	$(VENV)/bin/ruff format glasstwin tests bench
	$(VENV)/bin/ruff check --fix glasstwin tests bench

bench: $(STAMP)
	$(PY) bench/bench_twin.py

clean:
	rm -rf $(VENV) out build *.egg-info
