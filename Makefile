# One-command set-up: every target creates and uses the local .venv by itself.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
ROBOTS := $(basename $(notdir $(wildcard robots/*.yaml)))
ROBOT  ?= planar3

.PHONY: venv toolchains test test-latest demo bench firmware fuzz clean lint check verify help

help:
	@echo "make demo      generate the paper's arm, run RV and RVS, write tables and figures"
	@echo "make test      lint + the whole test suite (+ generated/ freshness check)"
	@echo "make test-latest  the suite in .venv-latest, on the newest dependencies allowed"
	@echo "make bench     benchmarks, JSON into bench/results/ (derive, kernels, sil, sweep,"
	@echo "               target, pil with the fault-rate table, a 1 h soak, the model API"
	@echo "               against Pinocchio, a whole hil-run process with and without figures,"
	@echo "               identification against the Cramer-Rao bound and on real-looking logs,"
	@echo "               every step a new user takes on seven arms nobody here tuned)"
	@echo "make check     regenerate every shipped robot in a temp dir and diff against generated/"
	@echo "make verify ROBOT=name   equivalence table for one generated package"
	@echo "make firmware ROBOT=name host firmware and the Cortex-M4F image (C2000 image when"
	@echo "                         CGT and C2000WARE are set)"
	@echo "make fuzz ROBOT=name     libFuzzer on the firmware decoder (FUZZ_SECONDS=300), then"
	@echo "                         long hypothesis passes over the Python decoder and loaders"
	@echo "make clean     remove the venv, build products and runs/"

venv: $(STAMP)

# the exact versions of constraints.txt: generated/ is reproducible byte for byte.
# The demo's venv is the package alone (what codegen and hil-run need); the tests' and
# benchmarks' venv adds the dev tools, the optional engines and the cross-check libraries
DEMO_STAMP := $(VENV)/.installed-demo
$(DEMO_STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -c constraints.txt -e .
	@touch $@

$(STAMP): $(DEMO_STAMP)
	$(BIN)/pip install --quiet -c constraints.txt -e '.[dev]'
	@# the independent rigid-body library the URDF tests compare with (tests/verify/
	@# test_pinocchio.py); where PyPI has no wheel for this machine those tests skip
	$(BIN)/pip install --quiet -c constraints.txt pin example-robot-data || \
		echo "make venv: pin/example-robot-data not installable here; the Pinocchio cross-check will skip"
	@touch $@

# 16-bit-int stand-ins for the C28x (docs/target.md), libFuzzer, and the Cortex-M4F
# target (arm-none-eabi-gcc with newlib, and QEMU to run it), from Debian, installed
# when missing and when we may (root, or sudo without a password); otherwise the tests
# that need them are skipped with the reason (and fail under CI=true, which can install)
TOOLCHAIN_PACKAGES := clang libclang-rt-dev gcc-avr avr-libc gcc-arm-none-eabi \
  libnewlib-arm-none-eabi qemu-system-arm cppcheck
toolchains:
	@if ! command -v clang >/dev/null || ! command -v avr-gcc >/dev/null || \
	    ! command -v arm-none-eabi-gcc >/dev/null || ! command -v qemu-system-arm >/dev/null || \
	    ! command -v cppcheck >/dev/null || \
	    ! ls "$$(clang -print-resource-dir 2>/dev/null)"/lib/linux/libclang_rt.fuzzer-*.a >/dev/null 2>&1; then \
	  if [ "$$(id -u)" = 0 ]; then SUDO=; elif sudo -n true 2>/dev/null; then SUDO="sudo -n"; \
	  else echo "toolchains: not root and no sudo: the stand-ins and the Cortex-M4F tools are" \
	    "not installed; the tests that need them will be skipped (install $(TOOLCHAIN_PACKAGES))"; exit 0; fi; \
	  echo "installing $(TOOLCHAIN_PACKAGES) ..."; \
	  ( $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq \
	    $(TOOLCHAIN_PACKAGES) >/dev/null ) || \
	    echo "toolchains: apt-get failed; the tests that need these tools will be skipped"; fi

lint: $(STAMP)
	$(BIN)/ruff check contract generator hil_runner tests bench

# both cores: pytest-xdist, one test file per worker at a time (a file's module-scoped
# packages are built once, in the worker that runs it)
test: $(STAMP) toolchains lint
	MANIPGEN_WERROR=1 $(BIN)/python -m pytest -q -n 2 --dist loadfile

# the suite on the newest versions pyproject.toml's ranges allow, not constraints.txt's:
# what a user who pip-installs today gets. Its own venv; every test but those marked
# pinned, which compare generated/ byte for byte (its manifests record the pinned versions)
LATEST := .venv-latest
test-latest: toolchains
	$(PYTHON) -m venv $(LATEST)
	$(LATEST)/bin/pip install --quiet --upgrade pip
	$(LATEST)/bin/pip install --quiet --upgrade -e '.[dev]'
	$(LATEST)/bin/pip install --quiet --upgrade pin example-robot-data || \
		echo "make test-latest: pin/example-robot-data not installable here; the Pinocchio cross-check will skip"
	$(LATEST)/bin/pip freeze --exclude-editable > $(LATEST)/versions.txt
	MANIPGEN_WERROR=1 $(LATEST)/bin/python -m pytest -q -n 2 --dist loadfile -m "not pinned"

check: $(STAMP)
	@for r in $(ROBOTS); do $(BIN)/codegen robots/$$r.yaml --check || exit 1; done

# The paper's reproduction: codegen, SIL runs of RV, RVS and the printed gains, compare.
demo: $(DEMO_STAMP)
	$(BIN)/codegen robots/planar3.yaml -v
	$(BIN)/hil-run sil --controller rv  --scenario scenarios/paper.yaml --out runs/paper-rv --force
	$(BIN)/hil-run sil --controller rvs --scenario scenarios/paper.yaml --out runs/paper-rvs --force
	$(BIN)/hil-run sil --controller rv  --scenario scenarios/paper-literal.yaml \
	  --out runs/paper-literal-rv --force
	$(BIN)/hil-run compare runs/paper-rv runs/paper-rvs runs/paper-literal-rv --out runs/paper --force
	@echo "tables: runs/paper/tables.md  claims: runs/paper/claims.md  figures: runs/paper/*.png"

bench: $(STAMP) toolchains
	@mkdir -p bench/results
	$(BIN)/python bench/derive.py --out bench/results/derive.json
	$(BIN)/python bench/kernels.py --out bench/results/kernels.json
	$(BIN)/python bench/sil.py --out bench/results/sil.json
	$(BIN)/python bench/sweep.py --out bench/results/sweep.json
	$(BIN)/python bench/target.py --out bench/results/target.json
	$(BIN)/python bench/pil.py --out bench/results/pil.json
	$(BIN)/python bench/soak.py --out bench/results/soak.json
	$(BIN)/python bench/model_api.py --out bench/results/model_api.json
	$(BIN)/python bench/process_time.py --out bench/results/process_time.json
	$(BIN)/python bench/identify.py --out bench/results/identify.json
	$(BIN)/python bench/identify_loop.py --out bench/results/identify_loop.json
	$(BIN)/python bench/identify_real.py --out bench/results/identify_real.json
	$(BIN)/python bench/mujoco.py --out bench/results/mujoco.json
	$(BIN)/python bench/new_arms.py --out bench/results/new_arms.json

# Per-kernel worst errors of a generated package against its spec (exit 1 on a mismatch)
verify: $(STAMP)
	$(BIN)/codegen verify generated/$(ROBOT)

# Host firmware always; the F2837xD image when TI's tools are given:
#   make firmware ROBOT=planar3 CGT=/opt/ti/ti-cgt-c2000_22.6.1.LTS C2000WARE=/opt/ti/C2000Ware_5_02_00_00
CGT       ?=
C2000WARE ?=
FW_OUT    := $(CURDIR)/build/firmware/$(ROBOT)
firmware: $(STAMP)
	@if [ ! -f generated/$(ROBOT)/manifest.json ]; then \
	  if [ -f robots/$(ROBOT).yaml ]; then $(BIN)/codegen robots/$(ROBOT).yaml; \
	  else echo "firmware: no generated/$(ROBOT)/ and no robots/$(ROBOT).yaml: run codegen on your spec first"; exit 2; fi; fi
	$(MAKE) --no-print-directory -C generated/$(ROBOT)/firmware host OUT=$(FW_OUT)
	@if command -v arm-none-eabi-gcc >/dev/null; then \
	  $(MAKE) --no-print-directory -C generated/$(ROBOT)/firmware cortex-m4 OUT=$(FW_OUT); \
	else echo "firmware: no arm-none-eabi-gcc: the Cortex-M4F image is skipped (make toolchains)"; fi
	@$(MAKE) --no-print-directory -C generated/$(ROBOT)/firmware c2000 OUT=$(FW_OUT) CGT=$(CGT) C2000WARE=$(C2000WARE)
	@echo "firmware: host build $(FW_OUT)/firmware_host"

# libFuzzer (ASan + UBSan) on the firmware's receive path, FUZZ_SECONDS long; then a
# long hypothesis pass over the Python decoder and the spec and scenario loaders
FUZZ_SECONDS ?= 300
FUZZ_EXAMPLES ?= 20000
fuzz: $(STAMP) toolchains
	$(BIN)/python -m hil_runner.link.fuzz generated/$(ROBOT) --seconds $(FUZZ_SECONDS)
	FUZZ_EXAMPLES=$(FUZZ_EXAMPLES) $(BIN)/python -m pytest -q -s tests/runner/link/test_protocol.py \
	  -k python_
	FUZZ_EXAMPLES=$(FUZZ_EXAMPLES) $(BIN)/python -m pytest -q -s tests/spec/test_spec_fuzz.py \
	  tests/runner/scenario/test_scenario_fuzz.py tests/runner/test_identify_fuzz.py

clean:
	rm -rf $(VENV) $(LATEST) build runs bench/results .pytest_cache .ruff_cache .hypothesis
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
