# Two commands on a fresh machine: `make demo` and `make test`.
#
# `make venv` builds .venv once; the stamp file is keyed on setup.py, so a
# re-run is a no-op until setup.py (its dependencies) changes.  It then
# compiles the numba kernels (JIT cache and the ahead-of-time module of
# `soft-gripper simulate`, soft_gripper/precompile.py), so that no user
# command compiles; that stamp is keyed on the kernel sources.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
KSTAMP := $(VENV)/.precompiled-stamp
KERNEL_SOURCES := $(wildcard soft_gripper/core/_generated.py soft_gripper/core/_fast_*.py \
                    soft_gripper/core/fast.py soft_gripper/precompile.py)
EXTRAS := ros,test,bags,plot
NODES  := gripper_sim pid_controller pose_predictor grasp_sequencer bag_recorder dc_motor_driver

.PHONY: venv test demo colcon-check clean-venv

venv: $(KSTAMP)

$(STAMP): setup.py
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	$(PY) -m pip install -e '.[$(EXTRAS)]'
	@touch $@

$(KSTAMP): $(STAMP) $(KERNEL_SOURCES)
	$(PY) -m soft_gripper.precompile
	@touch $@

test: venv
	$(PY) -m pytest -q test

demo: venv
	$(VENV)/bin/soft-gripper demo

# Build with colcon into a throw-away directory and check that the node
# executables land where `ros2 run soft_gripper <node>` looks for them.
colcon-check: venv
	@set -e; tmp=$$(mktemp -d); trap 'rm -rf "$$tmp"' EXIT; \
	PATH="$(CURDIR)/$(VENV)/bin:$$PATH" colcon --log-base "$$tmp/log" build \
	    --base-paths . --build-base "$$tmp/build" --install-base "$$tmp/install"; \
	for exe in $(NODES); do \
	    test -x "$$tmp/install/soft_gripper/lib/soft_gripper/$$exe" \
	        || { echo "colcon-check: $$exe not installed under lib/soft_gripper" >&2; exit 1; }; \
	done; \
	echo "colcon-check: OK ($$(ls "$$tmp/install/soft_gripper/lib/soft_gripper" | tr '\n' ' '))"

clean-venv:
	rm -rf $(VENV)

# The figures of docs/usage.md: the default (offline Table II) run recorded as
# a bag, then plotted, plus the fingertip model figure.
.PHONY: figures
figures: venv
	@set -e; tmp=$$(mktemp -d); trap 'rm -rf "$$tmp"' EXIT; \
	$(PY) -m soft_gripper.bag_commands record table2 --out "$$tmp/table2"; \
	$(PY) -m soft_gripper.bag_commands bag-info "$$tmp/table2"; \
	$(PY) -m soft_gripper.bag_commands plot "$$tmp/table2" --model fingertip --out docs/figures
