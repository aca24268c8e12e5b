# gazeattn: make install | test | demo | study | bench | lint | clean
PY      ?= python3
VENV    ?= .venv
TORCH   ?= torch==2.13.0
TORCH_INDEX ?=   # a PyTorch wheel index for $(TORCH), e.g. https://download.pytorch.org/whl/cu126 (docs/gpu.md)
BIN     := $(VENV)/bin
DEMO_CONFIG ?= configs/demo/pipeline.yaml
STUDY_CONFIG ?= configs/study/pipeline.yaml
SEEDS_CONFIG ?= configs/study/seeds.yaml
TEST_WORKERS ?= 2   # pytest-xdist workers of `make test` (the tests run one torch thread each)

.PHONY: help install test demo study study-seeds study-methods bench gpu-check lint clean

help:
	@echo "make install  create $(VENV), install $(TORCH) first (CPU build here), then gazeattn[dev]"
	@echo "make test     run the test suite (installs first if $(VENV) is missing)"
	@echo "make demo     run the whole paper on the synthetic world -> reports/demo/report.md"
	@echo "make study    does attention help the agents? 3 training-set sizes x 6 agents x 5 seeds -> reports/study/report.md"
	@echo "make study-seeds  the study, then its six agents at the largest size with 20 seeds each -> reports/study_seeds/report.md"
	@echo "make study-methods  the study, then the six gaze methods at its largest size -> reports/study_methods/report.md"
	@echo "make bench    run every benchmark in benchmarks/"
	@echo "make gpu-check  paper-size agent and gaze steps and a tiny fit + test on this machine's GPU (docs/gpu.md)"
	@echo "make lint     ruff"
	@echo "make clean    remove the logs, reports and data gazeattn generated (never a data set of yours)"

$(BIN)/gazeattn: pyproject.toml
	test -d $(VENV) || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q $(TORCH)$(if $(strip $(TORCH_INDEX)), --index-url $(strip $(TORCH_INDEX)))
	$(BIN)/pip install -q -e .[dev]
	touch $@

install: $(BIN)/gazeattn

# the tests also drive the CARLA agent with the real client wheel where it installs (Linux x86_64, Python
# 3.10-3.12: `pip install -e .[carla]`); elsewhere those tests skip and say why
$(VENV)/.carla-extra: pyproject.toml | $(BIN)/gazeattn
	$(BIN)/pip install -q -e .[dev,carla] || echo "make test: the carla wheel does not install here; its tests skip"
	touch $@

test: $(BIN)/gazeattn $(VENV)/.carla-extra
	$(BIN)/python -m pytest -n $(TEST_WORKERS) --dist loadgroup

demo: $(BIN)/gazeattn
	$(BIN)/gazeattn demo --config $(DEMO_CONFIG)

study: $(BIN)/gazeattn
	$(BIN)/gazeattn demo --config $(STUDY_CONFIG)

# the study first (its stages are skipped when complete), then its largest size's six agents with 20 seeds each
study-seeds: study
	$(BIN)/gazeattn demo --config $(SEEDS_CONFIG)

# the study first, then the six gaze methods at its largest size beside its raw, hard, dual and dual_raw
study-methods: study
	$(BIN)/gazeattn demo --config configs/study/methods.yaml

bench: $(BIN)/gazeattn
	@for f in benchmarks/bench_*.py; do echo "== $$f"; $(BIN)/python $$f || exit 1; done

gpu-check: $(BIN)/gazeattn
	$(BIN)/python benchmarks/gpu_check.py

lint: $(BIN)/gazeattn
	$(BIN)/ruff check gazeattn tests benchmarks

# only what gazeattn generated: folders carrying its .gazeattn-output marker (a data set of yours under data/ stays)
clean:
	PYTHONPATH=. $(PY) -c "from gazeattn.ownership import clean_command; clean_command()"
	rm -rf .pytest_cache .ruff_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
