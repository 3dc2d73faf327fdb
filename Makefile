# Two commands on a fresh machine: `make demo` and `make test`.
#
# `make venv` builds .venv once; the stamp file is keyed on setup.py, so a
# re-run is a no-op until setup.py (its dependencies) changes. It then
# registers the package in the venv's ament index (tools/register_ament.py),
# so that `ros2 run soft_gripper <node>` works with the venv on AMENT_PREFIX_PATH,
# and compiles the numba kernels (JIT cache and the ahead-of-time module of
# `soft-gripper simulate`, soft_gripper/precompile.py), so that no user
# command compiles; that stamp is keyed on the kernel sources.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
# the pip route's ament index entry (tools/register_ament.py): ros2 run / ros2 launch
AMENT  := $(VENV)/share/ament_index/resource_index/packages/soft_gripper
KSTAMP := $(VENV)/.precompiled-stamp
KERNEL_SOURCES := $(wildcard soft_gripper/core/generated/*.py soft_gripper/core/_fast_*.py \
                    soft_gripper/core/fast.py soft_gripper/precompile.py)
EXTRAS := ros,test,bags,plot,can,cluster
NODES  := gripper_sim pid_controller pose_predictor grasp_sequencer bag_recorder dc_motor_driver \
          object_joint_states cia402_driver

.PHONY: venv test demo colcon-check clean-venv

venv: $(AMENT) $(KSTAMP)

$(STAMP): setup.py
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	$(PY) -m pip install -e '.[$(EXTRAS)]'
	@touch $@

$(AMENT): $(STAMP) tools/register_ament.py
	$(PY) tools/register_ament.py

$(KSTAMP): $(STAMP) $(KERNEL_SOURCES)
	$(PY) -m soft_gripper.precompile
	@touch $@

test: venv
	$(PY) -m pytest -q --durations=30 test

demo: venv
	$(VENV)/bin/soft-gripper demo

# Build with colcon into a throw-away directory and check that the node
# executables land where `ros2 run soft_gripper <node>` looks for them, and the
# launch files, URDF, RViz view and parameter files where `ros2 launch` does.
SHARE_FILES := package.xml $(wildcard launch/*.launch.py urdf/*.urdf urdf/meshes/*.stl \
                 rviz/*.rviz config/*.yaml)
colcon-check: venv
	@set -e; tmp=$$(mktemp -d); trap 'rm -rf "$$tmp"' EXIT; \
	export PATH="$(CURDIR)/$(VENV)/bin:$$PATH"; \
	colcon --log-base "$$tmp/log" list --base-paths . | tee "$$tmp/list"; \
	grep -q '(ros.ament_python)' "$$tmp/list" \
	    || { echo "colcon-check: colcon list does not say ros.ament_python" >&2; exit 1; }; \
	colcon --log-base "$$tmp/log" build \
	    --base-paths . --build-base "$$tmp/build" --install-base "$$tmp/install"; \
	for exe in $(NODES); do \
	    test -x "$$tmp/install/soft_gripper/lib/soft_gripper/$$exe" \
	        || { echo "colcon-check: $$exe not installed under lib/soft_gripper" >&2; exit 1; }; \
	done; \
	for f in $(SHARE_FILES); do \
	    cmp -s "$$f" "$$tmp/install/soft_gripper/share/soft_gripper/$$f" \
	        || { echo "colcon-check: $$f not installed under share/soft_gripper" >&2; exit 1; }; \
	done; \
	test -f "$$tmp/install/soft_gripper/share/ament_index/resource_index/packages/soft_gripper" \
	    || { echo "colcon-check: no ament index entry" >&2; exit 1; }; \
	echo "colcon-check: OK (lib/soft_gripper: $$(ls "$$tmp/install/soft_gripper/lib/soft_gripper" | tr '\n' ' '))"; \
	echo "colcon-check: OK (share/soft_gripper: $(SHARE_FILES))"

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
