# Two commands on a fresh machine: `make run` and `make test`. Both are idempotent.
PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
export MUJOCO_GL ?= egl

.PHONY: install run test bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

# torch first, the CPU build from PyTorch's CPU index (a bare `torch` from PyPI is a multi-GB CUDA build);
# where that index cannot be reached, from the default index (or a local wheel).
$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet --retries 0 --timeout 15 --index-url https://download.pytorch.org/whl/cpu torch==2.13.0 \
		|| $(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e ".[dev,ray]"
	$(BIN)/pip install --quiet --no-deps openpi-client==0.1.2
	touch $(STAMP)

install: $(STAMP)

run: install
	$(BIN)/python -m benchmarks.run --agent mugil

# First the one-task-per-suite physics identity check (a BLAS or numba build that breaks it fails in a minute);
# then two pytest workers (one per core of the 2-core CI machine), a test module per worker; the slowest tests listed.
test: install
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python -m pytest -q -x -p no:cacheprovider "tests/envs/test_physics.py::test_exact_physics_is_bit_identical_on_one_task_per_suite"
	$(BIN)/python -m pytest -n 2 --dist loadscope --durations=15 \
		--deselect "tests/envs/test_physics.py::test_exact_physics_is_bit_identical_on_one_task_per_suite"

bench: install
	$(BIN)/python -m pytest tests/benchmarks --benchmark-enable -n 0
	$(BIN)/python -m benchmarks.perf.env_speed
	$(BIN)/python -m benchmarks.perf.fidelity
	$(BIN)/python -m benchmarks.perf.eval_scaling --ray

clean:
	rm -rf $(VENV)
