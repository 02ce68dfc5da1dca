# `make` sets up .venv on first use and runs the main job; `make test` runs the linters
# (ruff, import-linter), builds the docs site with --strict, and runs the test suite.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
export SDL_VIDEODRIVER ?= dummy
export SDL_AUDIODRIVER ?= dummy
DEMO_DIR ?= runs/demo
SEARCH_DEMO_DIR ?= runs/search-demo

.PHONY: all artefacts demo docs lint test venv clean-demo

# The main job: the paper's tables and figures and the comparison, from the stored CSVs.
all: artefacts

artefacts: table3 table4 figures compare tuners importance shift

venv: $(VENV)/.installed

# The pinned stack, then this project itself (editable, no further dependencies): the
# `reproduce` command and `import envs, agents, optimizer, reproduce` from anywhere.
$(VENV)/.installed: requirements.txt pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -r requirements.txt
	$(PY) -m pip install --no-deps --no-build-isolation -e .
	touch $@

# A few short DDPG episodes on both of the paper's envs, then a noiseless evaluation.
demo: venv
	$(VENV)/bin/reproduce train --env RobotArm-v0 --preset ddpg-gwo-paper --episodes 3 --time-steps 160 --out $(DEMO_DIR)/RobotArm-v0 --force
	$(VENV)/bin/reproduce evaluate $(DEMO_DIR)/RobotArm-v0 --episodes 2 --force
	$(VENV)/bin/reproduce train --env MountainCarContinuous-v0 --preset ddpg-gwo-paper --episodes 3 --time-steps 200 --out $(DEMO_DIR)/MountainCarContinuous-v0 --force
	$(VENV)/bin/reproduce evaluate $(DEMO_DIR)/MountainCarContinuous-v0 --episodes 2 --force

# A small real GWO search on both envs (4 wolves, 3 iterations, 4 episodes of 100 steps
# per wolf); see docs/SEARCH.md. Rerunning it resumes (a finished search is left as it is).
.PHONY: search-demo
search-demo: venv
	$(VENV)/bin/reproduce search --env RobotArm-v0 --wolves 4 --iterations 3 --max-episodes 4 --max-time-steps 100 --out $(SEARCH_DEMO_DIR)/RobotArm-v0 --resume
	$(VENV)/bin/reproduce search --env MountainCarContinuous-v0 --wolves 4 --iterations 3 --max-episodes 4 --max-time-steps 100 --out $(SEARCH_DEMO_DIR)/MountainCarContinuous-v0 --resume

# Side-by-side speed of the keras.io-style loop, the gym engine and the graph engine.
.PHONY: bench table3 table4 figures compare
bench: venv
	$(VENV)/bin/reproduce bench --out results/bench

RESULTS ?= results
table3: venv
	$(VENV)/bin/reproduce table3 --results $(RESULTS)
table4: venv
	$(VENV)/bin/reproduce table4 --results $(RESULTS)
figures: venv
	$(VENV)/bin/reproduce figures --results $(RESULTS)
# For the stored tree it also refreshes the parts of compare.md that README and
# docs/REPRODUCTION.md quote (reproduce/report/readme.py).
compare: venv
	$(VENV)/bin/reproduce compare --results $(RESULTS) $(if $(filter results,$(RESULTS)),--readme README.md --readme docs/REPRODUCTION.md)

# The tuner study (GWO against random search and TPE at equal env steps):
# results/tables/tuners.md from the stored benchmark searches and their held-out runs; for the
# stored tree it also refreshes docs/REPRODUCTION.md's excerpts of tuners.md.
.PHONY: tuners
tuners: venv
	$(VENV)/bin/reproduce tuners --results $(RESULTS) --if-stored $(if $(filter results,$(RESULTS)),--readme docs/REPRODUCTION.md)

# Which hyperparameters matter: importances from the stored searches' wolves (PED-ANOVA with
# bootstrap intervals, fANOVA beside; minutes): results/tables/importance.md and
# figures/importance.png (under RESULTS for another tree). For the stored tree it also
# refreshes README's and docs/REPRODUCTION.md's excerpts of importance.md.
.PHONY: importance
importance: venv
	$(VENV)/bin/reproduce importance --results $(RESULTS) $(if $(filter results,$(RESULTS)),--readme README.md --readme docs/REPRODUCTION.md)

# 2DRobot: what blocks learning -- joint limits, tanh saturation and success of the stored
# RobotArm-v0 actors under the evaluation protocol (minutes: it runs 100 actors, 2 at a time).
.PHONY: diagnose
diagnose: venv
	$(VENV)/bin/reproduce diagnose --results $(RESULTS) --workers 2

# Which seeds of 2DRobot's ddpg-gwo learn, and what they started from (initial actor, first
# action, first reset draws): results/tables/seeds_RobotArm-v0_ddpg-gwo.md (about a minute).
.PHONY: seeds
seeds: venv
	$(VENV)/bin/reproduce seeds --results $(RESULTS) --env RobotArm-v0 --preset ddpg-gwo

# Does GWO favour where the box puts its optimum? GWO and random search on shifted and
# reflected benchmark functions, no training: results/tables/shift.md (about 30 s).
.PHONY: shift
shift: venv
	$(VENV)/bin/reproduce shift-test

# The shift test (above); a surrogate of DDPG's hyperparameter landscape from every stored
# search's finished wolves, and how well it predicts the searches it did not see:
# results/tables/surrogate.md, its inputs under results/surrogate/, figures/surrogate_fidelity.png;
# then the tuner study's rounds rerun on it over 100 search seeds:
# results/tables/surrogate-search.md, its rows under results/surrogate/search/,
# figures/surrogate_search.png; for the stored tree it also refreshes README's and
# docs/REPRODUCTION.md's excerpts of surrogate-search.md. No training (the time is in docs/USAGE.md).
.PHONY: surrogate
surrogate: venv shift
	$(VENV)/bin/reproduce surrogate fit --results $(RESULTS)
	$(VENV)/bin/reproduce surrogate search --results $(RESULTS) $(if $(filter results,$(RESULTS)),--readme README.md --readme docs/REPRODUCTION.md)

# The stored-results pipeline: every run and search behind results/, then the artefacts.
# Finished runs are kept (a stopped rerun resumes); rerun-quick is the same pipeline on a
# tiny budget into a scratch directory.
.PHONY: rerun rerun-quick
RERUN_DIR ?= results
rerun: venv
	$(VENV)/bin/reproduce rerun --results $(RERUN_DIR)
rerun-quick: venv
	$(VENV)/bin/reproduce rerun --quick --results runs/rerun-quick

# ruff, then the layering (import-linter's contracts in pyproject.toml: the layers, and no
# import circle between sibling modules).
lint: venv
	$(VENV)/bin/ruff check .
	$(VENV)/bin/lint-imports

# The documentation site (mkdocs.yml, docs/) into site/; --strict: a broken link or anchor fails.
docs: venv
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --quiet

test: lint docs
	$(PY) -m pytest -n 2 --dist worksteal -q

clean-demo:
	rm -rf $(DEMO_DIR)
