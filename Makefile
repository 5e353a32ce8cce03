# Two commands: `make run` (the whole system) and `make test`. Both create .venv when missing.
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.tabletalk-installed
export MUJOCO_GL ?= egl
export HF_HUB_OFFLINE ?= 1

.PHONY: run test lint clean

$(STAMP): pyproject.toml $(wildcard */__init__.py)
	@test -x $(PY) || python3 -m venv $(VENV)
	@echo "installing into $(VENV) (first time only) ..."
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e '.[dev]'
	@touch $(STAMP)

run: $(STAMP)
	$(VENV)/bin/tabletalk up

# Two workers, one test file each at a time (a file's module fixtures stay in one process):
# most tests wait on the processes they start, so two at once fill the two cores.
test: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/pytest -n 2 --dist loadfile

lint: $(STAMP)
	$(VENV)/bin/ruff check . && $(VENV)/bin/ruff format --check .

clean:
	rm -rf $(VENV) build *.egg-info
