# NS-MAN: `make demo` runs the main job, `make test` the default test set. Both set up .venv first.
VENV ?= .venv
PY := $(VENV)/bin/python
export MUJOCO_GL ?= egl
export PYTHONHASHSEED := 0

.PHONY: setup test test-all demo app lint clean

setup: $(VENV)/.installed

# Installs retry: most wheels come over the network, and one interrupted download must not fail CI.
PIP_INSTALL := $(PY) -m pip install -q --retries 10 --resume-retries 10

$(VENV)/.installed: requirements.txt pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --retries 10 --upgrade pip
	for try in 1 2 3; do $(PIP_INSTALL) -r requirements.txt && break; \
	  test $$try = 3 && exit 1; echo "pip install failed (try $$try of 3); retrying in 20 s"; sleep 20; done
	$(PY) -m pip install -q --no-deps -e .
	touch $@

test: setup
	$(PY) -m pytest -m "not slow" -q

test-all: setup
	$(PY) -m pytest -q

demo: setup
	$(PY) scripts/demo.py $(DEMO_ARGS)   # e.g. make demo DEMO_ARGS="--force --jobs 2"

app: setup
	$(PY) -m nsman.app $(APP_ARGS)   # e.g. make app APP_ARGS="--ckpt-dir checkpoints/mini --port 7861"

lint: setup
	$(PY) -m ruff check nsman benchmarks scripts tests

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
