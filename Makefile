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
	$(PIP) install -q -e '.[dev,ray,warp,search]'
	touch $(STAMP)

install: $(STAMP)

# The main job on the default layout: build, train PPO from random weights on the timed engine
# (train/from_scratch.yaml, DEMO_MINUTES of wall time), export the brain, evaluate it on the physics engine
# beside the heuristics, record it, review it, draw the timetable.
DEMO_MINUTES ?= 2
DEMO_SEED ?= 1
demo: $(STAMP)
	mkdir -p $(OUT)
	$(VENV)/bin/glasstwin validate $(LAYOUT)
	$(VENV)/bin/glasstwin build-layout $(LAYOUT) -o $(OUT)/scene.xml --png $(OUT)/scene.png
	$(VENV)/bin/glasstwin bound $(LAYOUT)
	rm -rf $(OUT)/run
	$(VENV)/bin/glasstwin train $(LAYOUT) --config train/from_scratch.yaml --out $(OUT)/run --minutes $(DEMO_MINUTES) --seed $(DEMO_SEED)
	$(VENV)/bin/glasstwin eval $(LAYOUT) --policy $(OUT)/run/brain.onnx --hours 0.5 --rrd $(OUT)/eval.rrd
	$(VENV)/bin/glasstwin review $(OUT)/eval.rrd
	$(VENV)/bin/glasstwin timetable $(OUT)/eval.rrd -o $(OUT)/timetable.png --start-s 600 --span-s 600
	@echo "demo outputs in $(OUT): scene.xml scene.png run/ (brain.onnx, curves.png, tb/) eval.rrd timetable.png"
	@echo "open the recording with: $(VENV)/bin/rerun $(OUT)/eval.rrd"

test: $(STAMP)
	$(VENV)/bin/ruff check glasstwin tests bench
	$(PY) -m pytest -q -n 2 --durations=15

lint: $(STAMP)
	$(VENV)/bin/ruff check glasstwin tests bench
	$(VENV)/bin/ruff format --check glasstwin tests bench

format: $(STAMP)
	$(VENV)/bin/ruff format glasstwin tests bench
	$(VENV)/bin/ruff check --fix glasstwin tests bench

bench: $(STAMP)
	$(PY) bench/bench_twin.py
	$(PY) bench/bench_training.py --layout basic --config train/ppo_basic.yaml --minutes 10

clean:
	rm -rf $(VENV) out build *.egg-info
