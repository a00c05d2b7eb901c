# The two set-up commands of the README: `make demo` and `make test`.
# Each creates .venv when absent and installs exactly the versions in requirements/main.txt (pip
# constraints; `make lock` regenerates it from the ranges in pyproject.toml). torch==2.13.0 (a CPU
# build on this machine's disk) goes in first, so nothing that depends on torch pulls a CUDA build.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
LOCK := requirements/main.txt
LEROBOT_LOCK := requirements/lerobot.txt
LEROBOT_LATEST_LOCK := requirements/lerobot-latest.txt
LINT_PATHS := gaitdata learners replay tests bench requirements
PYTEST := -m pytest -n 2 --dist loadfile -q

.PHONY: demo test lint bench install lock test-latest clean mutate fuzz

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml $(LOCK) | $(BIN)/python
	$(BIN)/pip install -q -c $(LOCK) pip
	$(BIN)/pip install -q -c $(LOCK) torch==2.13.0
	$(BIN)/pip install -q -c $(LOCK) -e ".[all,dev]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/gait demo

test: $(STAMP)
	$(BIN)/python $(PYTEST)
	$(MAKE) lint

lint: $(STAMP)
	$(BIN)/ruff check $(LINT_PATHS)
	$(BIN)/mypy

bench: $(STAMP)
	for b in bench/bench_*.py; do $(BIN)/python $$b || exit 1; done

# Regenerate the lock files from the ranges (newest releases the ranges allow), each in a fresh
# environment under .cache/; review the diff it prints, then commit requirements/. The newest-lerobot
# lock is made with the Python >= 3.12 tests/compat/newest_python.py finds (none: make lock fails there).
lock:
	rm -rf .cache/lock-env .cache/lock-lerobot-env
	$(PYTHON) -m venv .cache/lock-env
	.cache/lock-env/bin/pip install -q --upgrade pip
	.cache/lock-env/bin/pip install -q torch==2.13.0
	.cache/lock-env/bin/pip install -q -e ".[all,dev]"
	.cache/lock-env/bin/pip freeze --all --exclude-editable > .cache/lock-main.freeze
	$(PYTHON) requirements/lock.py diff $(LOCK) .cache/lock-main.freeze || true
	$(PYTHON) requirements/lock.py write $(LOCK) .cache/lock-main.freeze 'pip install -e ".[all,dev]"'
	GAITDATA_LEROBOT_LOCK= bash tests/compat/make_lerobot_env.sh .cache/lock-lerobot-env
	.cache/lock-lerobot-env/bin/pip freeze --all > .cache/lock-lerobot.freeze
	$(PYTHON) requirements/lock.py diff $(LEROBOT_LOCK) .cache/lock-lerobot.freeze || true
	$(PYTHON) requirements/lock.py write $(LEROBOT_LOCK) .cache/lock-lerobot.freeze 'tests/compat/make_lerobot_env.sh'
	py312="$$($(PYTHON) tests/compat/newest_python.py)" && rm -rf .cache/lock-lerobot-latest-env && \
	PYTHON="$$py312" GAITDATA_LEROBOT_VERSION='>=0.5' GAITDATA_LEROBOT_LOCK= \
	    bash tests/compat/make_lerobot_env.sh .cache/lock-lerobot-latest-env
	.cache/lock-lerobot-latest-env/bin/pip freeze --all > .cache/lock-lerobot-latest.freeze
	$(PYTHON) requirements/lock.py diff $(LEROBOT_LATEST_LOCK) .cache/lock-lerobot-latest.freeze || true
	.cache/lock-lerobot-latest-env/bin/python requirements/lock.py write $(LEROBOT_LATEST_LOCK) \
	    .cache/lock-lerobot-latest.freeze "tests/compat/make_lerobot_env.sh with GAITDATA_LEROBOT_VERSION='>=0.5'"

# Drift before users see it: the suite and lint against the newest releases the ranges allow, in
# environments of their own (.cache/latest-env, .cache/lerobot-env-latest,
# .cache/lerobot-latest-env-unlocked); prints what changed
# against the lock files first. Not part of .ci/run. The lock-equality test is left out here: this
# environment is unlocked by design, and the diff printed above is its report.
LATEST := .cache/latest-env
LEROBOT_LATEST := $(CURDIR)/.cache/lerobot-env-latest
LEROBOT_NEWEST := $(CURDIR)/.cache/lerobot-latest-env-unlocked
test-latest:
	rm -rf $(LATEST) $(LEROBOT_LATEST) $(LEROBOT_NEWEST)
	$(PYTHON) -m venv $(LATEST)
	$(LATEST)/bin/pip install -q --upgrade pip
	$(LATEST)/bin/pip install -q torch==2.13.0
	$(LATEST)/bin/pip install -q --upgrade --upgrade-strategy eager -e ".[all,dev]"
	GAITDATA_LEROBOT_LOCK= bash tests/compat/make_lerobot_env.sh $(LEROBOT_LATEST)
	$(LATEST)/bin/pip freeze --all --exclude-editable > .cache/latest-main.freeze
	$(LEROBOT_LATEST)/bin/pip freeze --all > .cache/latest-lerobot.freeze
	$(PYTHON) requirements/lock.py diff $(LOCK) .cache/latest-main.freeze
	$(PYTHON) requirements/lock.py diff $(LEROBOT_LOCK) .cache/latest-lerobot.freeze
	GAITDATA_LEROBOT_LOCK= GAITDATA_LEROBOT_ENV=$(LEROBOT_LATEST) \
	GAITDATA_LEROBOT_LATEST_LOCK= GAITDATA_LEROBOT_LATEST_ENV=$(LEROBOT_NEWEST) \
	    $(LATEST)/bin/python $(PYTEST) --deselect tests/test_lock.py::test_installed_distributions_equal_the_lock
	$(LATEST)/bin/ruff check $(LINT_PATHS)
	$(LATEST)/bin/mypy
	@echo "test-latest: the suite and lint pass on the newest releases (changes listed above)"

# Mutation testing (not part of .ci/run, nor of `make test`): mutmut in its own environment
# (.cache/mutmut-env, created on first use) over the modules that decide numbers or verdicts, each
# module's mutants against its own fast unit tests, niced; writes the score per module and the
# survivors to docs/mutation.md. One group: `make mutate GROUPS="gates tiers"`.
mutate: $(STAMP)
	$(BIN)/python tests/mutation/run.py $(GROUPS)

# The fuzzer at length (not part of .ci/run): many more examples than CI's 6, new inputs each run;
# sized to end with a verdict in <= 15 min on the shared 2-core machine (docs/mutation.md).
# The reader's child (MAT / C3D) gets 512 MB and 60 s: a damaged length field fails fast.
FUZZ_EXAMPLES ?= 250
fuzz: $(STAMP)
	GAITDATA_FUZZ_EXAMPLES=$(FUZZ_EXAMPLES) GAITDATA_FUZZ_RANDOM=1 GAITDATA_FUZZ_MEMORY_MB=4096 \
	    GAITDATA_READER_MEMORY_MB=512 GAITDATA_READER_TIMEOUT_S=60 \
	    $(BIN)/python -m pytest -q -p no:cacheprovider --durations=0 tests/gaitdata/test_fuzz_real_files.py

clean:
	rm -rf $(VENV) .cache demo-output
