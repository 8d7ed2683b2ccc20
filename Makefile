# One-command set-up: every target creates and uses the local .venv by itself.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
ROBOTS := $(basename $(notdir $(wildcard robots/*.yaml)))
ROBOT  ?= planar3

.PHONY: venv toolchains test demo bench firmware clean lint check verify help

help:
	@echo "make demo      generate the paper's arm, run RV and RVS, write tables and figures"
	@echo "make test      lint + the whole test suite (+ generated/ freshness check)"
	@echo "make bench     benchmarks, JSON into bench/results/"
	@echo "make check     regenerate every shipped robot in a temp dir and diff against generated/"
	@echo "make verify ROBOT=name   equivalence table for one generated package"
	@echo "make firmware ROBOT=name host firmware (C2000 image when cl2000 is found)"
	@echo "make clean     remove the venv, build products and runs/"

venv: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	@touch $@

# 16-bit-int stand-ins for the C28x (TARGET.md), from Debian, installed when missing
toolchains:
	@if ! command -v clang >/dev/null || ! command -v avr-gcc >/dev/null; then \
	  echo "installing clang, gcc-avr, avr-libc (stand-in cross compilers) ..."; \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq \
	    clang gcc-avr avr-libc >/dev/null; fi

lint: $(STAMP)
	$(BIN)/ruff check generator hil_runner tests bench

test: $(STAMP) toolchains lint
	$(BIN)/python -m pytest -q

check: $(STAMP)
	@for r in $(ROBOTS); do $(BIN)/codegen robots/$$r.yaml --check || exit 1; done

# The paper's reproduction: codegen, SIL runs of RV, RVS and the printed gains, compare.
demo: $(STAMP)
	$(BIN)/codegen robots/planar3.yaml -v
	$(BIN)/hil-run sil --controller rv  --scenario scenarios/paper.yaml --out runs/paper-rv --force
	$(BIN)/hil-run sil --controller rvs --scenario scenarios/paper.yaml --out runs/paper-rvs --force
	$(BIN)/hil-run sil --controller rv  --scenario scenarios/paper-literal.yaml \
	  --out runs/paper-literal-rv --force
	$(BIN)/hil-run compare runs/paper-rv runs/paper-rvs runs/paper-literal-rv --out runs/paper --force
	@echo "tables: runs/paper/tables.md  claims: runs/paper/claims.md  figures: runs/paper/*.png"

bench: $(STAMP)
	@mkdir -p bench/results
	$(BIN)/python bench/derive.py --out bench/results/derive.json
	$(BIN)/python bench/kernels.py --out bench/results/kernels.json
	$(BIN)/python bench/sil.py --out bench/results/sil.json

clean:
	rm -rf $(VENV) build runs bench/results .pytest_cache .ruff_cache .hypothesis
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
