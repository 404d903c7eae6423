# MEE for Blender. `make demo` and `make test` set everything up on a fresh machine.
# The Python environment lives in a cache outside the clone (keyed by requirements.txt) and
# is linked as .venv, so CI and later clones reuse it instead of reinstalling 1.5 GB.

PYTHON ?= python3.11
CACHE ?= $(HOME)/.cache/mee-for-blender
REQ_HASH := $(shell cat requirements.txt requirements-nodeps.txt | sha256sum | cut -c1-12)
VENV := $(CACHE)/venv-$(REQ_HASH)
NODE_DIR := $(CACHE)/node
GLTF_VALIDATOR := gltf-validator@2.0.0-dev.3.10
PY := .venv/bin/python
# The other test legs: the Blender-facing tests in the bpy module of each Blender LTS named
# in BLENDER_LEGS, each with requirements-blender-VERSION.txt and the Python that Blender
# embeds: 3.11 for 4.2 and 4.5, 3.13 for 5.2. pyenv machines need PYENV_VERSION to find
# python3.13 (set for that command only); elsewhere it is ignored.
BLENDER_LEGS := 4.2 4.5 5.2
PYTHON_BLENDER_4.2 ?= $(PYTHON)
PYTHON_BLENDER_4.5 ?= $(PYTHON)
PYTHON_BLENDER_5.2 ?= PYENV_VERSION=$${PYENV_VERSION:-3.13.0} python3.13
blender_venv = $(CACHE)/venv-blender-$(1)-$(shell cat requirements-blender-$(1).txt | sha256sum | cut -c1-12)
#: The tests that touch Blender: extension install, import, keys, exports, panels, jobs.
BLENDER_TESTS := tests/test_blender_scene.py tests/test_blender_export_presets.py tests/test_extension_package.py \
                 tests/test_blender_take.py tests/test_blender_take_scene.py tests/test_blender_keypoints.py tests/test_jobs.py \
                 tests/test_blender_retarget.py tests/test_blender_workflow.py
export MEE_NODE_MODULES := $(NODE_DIR)/node_modules
# Test processes side by side (pytest-xdist), a test file each: the synthetic takes render on
# one core, so a second worker halves the run. Shared takes are rendered once (tests/conftest.py).
TEST_WORKERS ?= 2
PYTEST_WORKERS := -n $(TEST_WORKERS) --dist loadfile

# Shared libraries the bpy module links even when headless (Debian package names).
BPY_LIBS := libGL.so.1:libgl1 libX11.so.6:libx11-6 libXi.so.6:libxi6 libXrender.so.1:libxrender1 \
            libSM.so.6:libsm6 libXext.so.6:libxext6 libXfixes.so.3:libxfixes3 libxkbcommon.so.0:libxkbcommon0

.PHONY: setup demo test test-blenders bench lint extension clean $(BLENDER_LEGS:%=setup-blender-%) $(BLENDER_LEGS:%=test-blender-%)

setup: .venv/.ready $(NODE_DIR)/.ready

.venv/.ready: requirements.txt requirements-nodeps.txt
	@command -v $(PYTHON) >/dev/null || { echo "setup: $(PYTHON) is needed (Blender 4.2-5.0 embed Python 3.11)"; exit 1; }
	@missing=""; for pair in $(BPY_LIBS); do lib=$${pair%%:*}; pkg=$${pair##*:}; \
	  ldconfig -p | grep -q "$$lib" || missing="$$missing $$pkg"; done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "setup: installing system libraries bpy needs:$$missing"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing; \
	  else echo "setup: bpy needs these system libraries: sudo apt-get install$$missing"; exit 1; fi; fi
	@if [ ! -f $(VENV)/.complete ]; then \
	  echo "setup: creating $(VENV) (first run only; several minutes)"; \
	  rm -rf $(VENV) && $(PYTHON) -m venv $(VENV) && \
	  $(VENV)/bin/pip install -q --disable-pip-version-check -r requirements.txt && \
	  $(VENV)/bin/pip install -q --disable-pip-version-check --no-deps -r requirements-nodeps.txt && \
	  touch $(VENV)/.complete; fi
	ln -sfn $(VENV) .venv
	@touch .venv/.ready

$(NODE_DIR)/.ready:
	@command -v npm >/dev/null || { echo "setup: node and npm are needed for the glTF validator"; exit 1; }
	mkdir -p $(NODE_DIR)
	cd $(NODE_DIR) && npm install --silent --no-audit --no-fund --no-save $(GLTF_VALIDATOR)
	@touch $@

# The environment is keyed by its requirements' hash, so a fresh clone (whose files are all
# new) reuses it; only a missing .complete rebuilds it.
$(BLENDER_LEGS:%=setup-blender-%): setup-blender-%: requirements-blender-%.txt
	@$(PYTHON_BLENDER_$*) --version >/dev/null 2>&1 || { echo "setup-blender-$*: $(PYTHON_BLENDER_$*) is needed (the Python Blender $* embeds)"; exit 1; }
	@if [ ! -f $(call blender_venv,$*)/.complete ]; then \
	  echo "setup-blender-$*: creating $(call blender_venv,$*) (first run only; several minutes)"; \
	  rm -rf $(call blender_venv,$*) && $(PYTHON_BLENDER_$*) -m venv $(call blender_venv,$*) && \
	  $(call blender_venv,$*)/bin/pip install -q --disable-pip-version-check -r requirements-blender-$*.txt && \
	  touch $(call blender_venv,$*)/.complete; fi

demo: setup
	$(PY) -m mee_addon demo --out out

test: setup
	$(PY) -m pytest -q $(PYTEST_WORKERS)

# The Blender-facing tests again in each leg's Blender; the capture stages that need torch run
# in the project's own environment, as a user's Engine Python.
$(BLENDER_LEGS:%=test-blender-%): test-blender-%: setup setup-blender-%
	MEE_TEST_ENGINE_PYTHON=$(CURDIR)/$(PY) $(call blender_venv,$*)/bin/python -m pytest -q -p no:cacheprovider $(PYTEST_WORKERS) $(BLENDER_TESTS)

test-blenders: $(BLENDER_LEGS:%=test-blender-%)

bench: setup
	$(PY) -m mee_addon bench --json

lint: setup
	$(PY) -m ruff check .

# The installable extension zips, one per platform (linux-x64, windows-x64, macos-arm64), each
# with the wheels extension-wheels.txt pins for Python 3.11 and 3.13, built by Blender's own tool.
extension: setup
	$(PY) scripts/build_extension.py --output-dir dist

clean:
	rm -rf out dist .venv .pytest_cache
