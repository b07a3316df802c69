VENV ?= .venv
PY := $(VENV)/bin/python
PYTEST_ARGS ?=
STAMP := $(VENV)/.installed

.PHONY: install train test test-all lint clean

$(STAMP): pyproject.toml constraints.txt
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -c constraints.txt -e '.[dev,wandb,tensorboard,data,slurm,export,postgres,dashboard,corruptions]'
	touch $(STAMP)

install: $(STAMP)

train: $(STAMP)
	$(PY) train.py

# The edit loop: everything but the slow tests (a few minutes).
test: $(STAMP)
	$(PY) -m pytest -q -m "not slow" $(PYTEST_ARGS)

# What CI runs (.ci/run): every test, the service tests against scripts/{slurm,postgres}-local.sh.
test-all: $(STAMP)
	$(PY) -m pytest -q $(PYTEST_ARGS)

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

clean:
	rm -rf $(VENV) outputs/*/ .cache
