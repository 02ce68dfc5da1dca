# `make` sets up .venv on first use and runs the main job; `make test` runs the test suite.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
export PYTHONPATH := $(CURDIR)
export SDL_VIDEODRIVER ?= dummy
export SDL_AUDIODRIVER ?= dummy
DEMO_DIR ?= runs/demo

.PHONY: all demo test venv clean-demo

all: demo

venv: $(VENV)/.installed

$(VENV)/.installed: requirements.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -r requirements.txt
	touch $@

# A few short DDPG episodes on both of the paper's envs, then a noiseless evaluation.
demo: venv
	$(PY) -m reproduce train --env RobotArm-v0 --preset ddpg-gwo-paper --episodes 3 --time-steps 160 --out $(DEMO_DIR)/RobotArm-v0 --force
	$(PY) -m reproduce evaluate $(DEMO_DIR)/RobotArm-v0 --episodes 2 --force
	$(PY) -m reproduce train --env MountainCarContinuous-v0 --preset ddpg-gwo-paper --episodes 3 --time-steps 200 --out $(DEMO_DIR)/MountainCarContinuous-v0 --force
	$(PY) -m reproduce evaluate $(DEMO_DIR)/MountainCarContinuous-v0 --episodes 2 --force

test: venv
	$(PY) -m pytest -n 2 -q

clean-demo:
	rm -rf $(DEMO_DIR)
