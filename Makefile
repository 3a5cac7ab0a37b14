# balance_env: two commands do all the set-up on a fresh machine.
#   make evaluate   create .venv if missing, install, run the default benchmark comparison
#   make test       create .venv if missing, install, run the test suite
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# -n auto: one pytest-xdist worker per core
PYTEST_ARGS ?= -q -n auto
EVALUATE_ARGS ?= --resume

.PHONY: install test evaluate lint bench clean

$(PY):
	python3 -m venv $(VENV)

# The CPU build of torch lies on disk; install it first so pip never pulls a CUDA build.
# Every extra is installed (rl, zoo, plots, video, ray, dev), so that the tests exercise the
# agents, rl-zoo3 on the project's hyperparameter files, the plots and evaluate --backend ray.
$(STAMP): $(PY) pyproject.toml constraints.txt
	$(PY) -m pip install -q --upgrade pip
	$(PY) -c "import torch" 2>/dev/null || $(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -c constraints.txt -e ".[all,dev]"
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	MUJOCO_GL=egl $(PY) -m pytest $(PYTEST_ARGS)

evaluate: $(STAMP)
	MUJOCO_GL=egl $(PY) evaluate.py $(EVALUATE_ARGS)

lint: $(STAMP)
	$(VENV)/bin/ruff check balance_env agents tests benchmarks scripts train.py evaluate.py

bench: $(STAMP)
	$(PY) benchmarks/bench_control.py

clean:
	rm -rf $(VENV) .pytest_cache
