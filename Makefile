# The two set-up commands of the README:
#   make demo   install everything into .venv and run the main job on its defaults
#   make test   install everything into .venv and run the test suite
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
OUT ?= out

# the studies of docs/reproduction.md: the paper's section IV (studies/claims.toml judges their
# claims), on the paper profile and the default device
PAPER_STUDIES := speeds pelvis_mass com_offset other_model_gait pushes
# the exact versions every install gets (ENVIRONMENT.md, "Pinned installs"; `make lock` refreshes it)
LOCK := constraints.txt
# the library the committed results ran on; every study of `make reproduce`, `beside` and
# `stability` walks it (docs/reproduction.md, "The library")
LIBRARY ?= results/library.json
# the nominal library's recipe: its options, and the files `exotools gait build` reads (its
# modules and their TOML files, derived from their imports by exotools/build_sources.py),
# with the lock: a change to any of them rebuilds $(OUT)/library.json
LIBRARY_ARGS := --velocities 0.05:0.25:0.025
GAIT_SOURCES := $(shell $(PYTHON) exotools/build_sources.py gait-build) $(LOCK)
ifeq ($(filter gait_opt/library_build.py,$(GAIT_SOURCES)),)
$(error exotools/build_sources.py listed no gait build sources (is $(PYTHON) Python 3?))
endif

.PHONY: demo robot talos romeo requirements reproduce deficit beside stability stability-robust falls robust jiminy crosscheck library lock browser test lint format install clean

$(BIN)/.installed: pyproject.toml $(LOCK)
	$(PYTHON) -c 'import sys; sys.exit("exotools needs Python 3.11 or newer" if sys.version_info < (3, 11) else 0)'
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c $(LOCK) -e ".[dev]"
	touch $@

install: $(BIN)/.installed

demo: install
	mkdir -p $(OUT)
	$(BIN)/exotools model build -o $(OUT)/model.urdf
	$(BIN)/exotools model show -o $(OUT)/model.html
	$(BIN)/exotools gait build --velocities 0.05:0.20:0.025 --jobs 2 -o $(OUT)/demo_library.json
	$(BIN)/exotools gait plot $(OUT)/demo_library.json --velocity 0.15 -o $(OUT)/gait.png
	$(BIN)/exotools simulate --library $(OUT)/demo_library.json --velocity 0.15 --duration 50 \
		--regulator adaptive --estimator inekf --push 30:0.1:-200 --html --out $(OUT)/demo_run

# any biped of models/ (docs/robots.md), ROBOT=talos by default: its library on its own landing
# requirements (its description names them: robot.requirements) on the exoskeleton's grid,
# checked and compared with the committed one, then a 50 s walk from rest at 0.15 m/s with the
# paper's baseline controller; `make talos` and `make romeo` are this with ROBOT set. One job,
# as the committed libraries were built: the speeds are one chain of warm starts, and two
# chains (--jobs 2) reach other optima at the slow speeds (Talos: up to 1.1 rad of Bezier)
ROBOT ?= talos
ROBOT_FILE = models/$(ROBOT).toml
ROBOT_LIBRARY = $(OUT)/$(ROBOT)_library.json
robot: install
	mkdir -p $(OUT)
	$(BIN)/exotools model show --robot $(ROBOT_FILE) -o $(OUT)/$(ROBOT).html
	$(BIN)/exotools gait build --robot $(ROBOT_FILE) $(LIBRARY_ARGS) --jobs 1 -o $(ROBOT_LIBRARY)
	$(BIN)/exotools gait check $(ROBOT_LIBRARY)
	-$(BIN)/exotools gait compare $(ROBOT_LIBRARY) results/library_$(ROBOT).json
	$(BIN)/exotools simulate --robot $(ROBOT_FILE) --library $(ROBOT_LIBRARY) --velocity 0.15 \
		--duration 50 --regulator lateral --html --out $(OUT)/$(ROBOT)_walk

talos romeo:
	$(MAKE) robot ROBOT=$@

# a robot's requirements re-derived on its committed library (docs/robots.md, "Requirements"):
# its landings from the orbit, then the rules; the result is written beside the description's
# own file, and the command says whether the library meets them (a consistent point)
requirements: install
	$(BIN)/exotools gait landing results/library_$(ROBOT).json --robot $(ROBOT_FILE) \
		--seeds 0,1,2 --start orbit --duration 16 --jobs 2 --out $(OUT)/landing_$(ROBOT)
	$(BIN)/exotools gait requirements $(OUT)/landing_$(ROBOT)/results.json \
		-o $(OUT)/$(ROBOT)_requirements.toml

# the recipe's options as last asked for, in a file rewritten (so newer than the library) only
# when they change; written as the makefile is read, so that `make -n` sees it too
ifneq ($(filter library $(OUT)/library.json,$(MAKECMDGOALS)),)
$(shell mkdir -p $(OUT) && (echo '$(LIBRARY_ARGS)' | cmp -s - $(OUT)/library.args || \
	echo '$(LIBRARY_ARGS)' > $(OUT)/library.args))
endif
$(OUT)/library.args:
	mkdir -p $(OUT)
	echo '$(LIBRARY_ARGS)' > $@

# the nominal library (docs/gait_optimization.md), rebuilt from scratch when the code, options
# or versions that make it changed (its created_by names the commit that built it)
$(OUT)/library.json: $(GAIT_SOURCES) $(OUT)/library.args | install
	mkdir -p $(OUT)
	rm -f $@
	$(BIN)/exotools gait build $(LIBRARY_ARGS) --jobs 2 -o $@

# a rebuild of the nominal library, compared gait by gait with the committed one: the content
# hashes, then each gait's largest differences (to commit it: cp $(OUT)/library.json $(LIBRARY))
library: $(OUT)/library.json
	@if [ -f $(LIBRARY) ]; then \
		$(BIN)/exotools gait compare $(LIBRARY) $(OUT)/library.json || [ $$? -eq 1 ]; \
	else echo "$(LIBRARY) is not committed yet: nothing to compare $(OUT)/library.json with"; fi

ifneq ($(LIBRARY),$(OUT)/library.json)
$(LIBRARY):
	@echo "$(LIBRARY), the library the results ran on, is missing: build one with 'make library'" \
		"and copy $(OUT)/library.json there, or give LIBRARY=PATH" >&2; exit 1
endif

# every paper study on the committed library, on the paper's ground under both switching rules
# and on the robust gaits (resumable: finished cases are kept), then
# results/ and docs/reproduction.md
reproduce: install $(LIBRARY)
	mkdir -p $(OUT)
	date -u +"reproduce started %FT%TZ at commit $$(git rev-parse --short HEAD)" > $(OUT)/reproduce.log
	# a study whose cases the simulator failed exits 1 and is published with them (its table
	# counts them); bad input exits 2 and stops here
	for s in $(PAPER_STUDIES); do \
		$(BIN)/exotools study run studies/$$s.toml --library $(LIBRARY) --jobs 2 \
			--out $(OUT)/reproduce/$$s; [ $$? -le 1 ] || exit 2; \
		$(BIN)/exotools study run studies/$$s.toml --library $(LIBRARY) --jobs 2 \
			--plant paper-ground --out $(OUT)/reproduce/$${s}_paper_ground; [ $$? -le 1 ] || exit 2; \
		$(BIN)/exotools study run studies/$$s.toml --library $(LIBRARY) --jobs 2 \
			--plant paper-ground --switching clock \
			--out $(OUT)/reproduce/$${s}_paper_ground_clock; [ $$? -le 1 ] || exit 2; \
		$(BIN)/exotools study run studies/$$s.toml --gaits robust --jobs 2 \
			--out $(OUT)/reproduce/$${s}_robust; [ $$? -le 1 ] || exit 2; \
	done
	$(BIN)/exotools study publish $(addprefix $(OUT)/reproduce/,$(PAPER_STUDIES)) \
		$(addsuffix _paper_ground,$(addprefix $(OUT)/reproduce/,$(PAPER_STUDIES))) \
		$(addsuffix _paper_ground_clock,$(addprefix $(OUT)/reproduce/,$(PAPER_STUDIES))) \
		$(addsuffix _robust,$(addprefix $(OUT)/reproduce/,$(PAPER_STUDIES))) \
		--results results
	$(BIN)/exotools study page studies/claims.toml --results results --page docs/reproduction.md
	date -u +"reproduce finished %FT%TZ" >> $(OUT)/reproduce.log

# the regulators where there is a speed to correct, on both profiles (docs/adaptive.md, "A test
# bed with a deficit"): its two studies, then their table judged by studies/deficit_claims.toml
DEFICIT_STUDIES := deficit_paper deficit_extended
deficit: install $(LIBRARY)
	for s in $(DEFICIT_STUDIES); do \
		$(BIN)/exotools study run studies/$$s.toml --library $(LIBRARY) --jobs 2 \
			--out $(OUT)/reproduce/$$s || exit 1; \
	done
	$(BIN)/exotools study publish $(addprefix $(OUT)/reproduce/,$(DEFICIT_STUDIES)) --results results
	$(BIN)/python -m exotools.studies.deficit $(addprefix results/,$(DEFICIT_STUDIES)) \
		--criteria studies/deficit_claims.toml --nominal results/speeds --out results/deficit

# the paper's scenarios beside the paper's rows: the extended profile, and the rigid plant
BESIDE_STUDIES := extended_profile rigid_plant
beside: install $(LIBRARY)
	for s in $(BESIDE_STUDIES); do \
		$(BIN)/exotools study run studies/$$s.toml --library $(LIBRARY) --jobs 2 \
			--out $(OUT)/reproduce/$$s || exit 1; \
	done
	$(BIN)/exotools study publish $(addprefix $(OUT)/reproduce/,$(BESIDE_STUDIES)) --results results
	$(BIN)/exotools study page studies/claims.toml --results results --page docs/reproduction.md

# each gait's return-map multipliers (docs/stability.md): the nominal device without and with
# the lateral regulator and the rigid plant, stored in a copy of the library; at 0.1 m/s also
# the device on the rigid plant's contact (what makes the device's map rough) and both plants
# at half the time step (the step's convergence check); then results/stability
stability: install $(LIBRARY)
	$(BIN)/exotools gait stability $(LIBRARY) --plant device --regulator none --jobs 2 \
		-o $(OUT)/stability_library.json
	$(BIN)/exotools gait stability $(OUT)/stability_library.json --plant rigid --jobs 2
	$(BIN)/exotools gait stability $(OUT)/stability_library.json --plant device \
		--regulator lateral --jobs 2
	$(BIN)/exotools gait stability $(OUT)/stability_library.json --velocities 0.1 \
		--plant device --plant-overrides 'contact = { model = "rigid" }' --jobs 2
	for plant in device rigid; do \
		$(BIN)/exotools gait stability $(OUT)/stability_library.json --velocities 0.1 \
			--plant $$plant --time-step 0.0005 --jobs 2 || exit 1; \
	done
	$(BIN)/python -m exotools.stability.publish $(OUT)/stability_library.json results/stability

# the robust library's two device loops, without and with the lateral regulator (the ones the
# nominal library's claims rest on), then results/stability_robust
stability-robust: install
	$(BIN)/exotools gait stability $(ROBUST_LIBRARY) --plant device --regulator none --jobs 2 \
		-o $(OUT)/stability_library_robust.json
	$(BIN)/exotools gait stability $(OUT)/stability_library_robust.json --plant device \
		--regulator lateral --jobs 2
	$(BIN)/python -m exotools.stability.publish $(OUT)/stability_library_robust.json \
		results/stability_robust

# the paper's simulator in its own environment (jiminy-py bundles its own Pinocchio), pinned
JIMINY_VENV ?= .venv-jiminy
JIMINY_LOCK := exotools/crosscheck/jiminy-lock.txt
$(JIMINY_VENV)/.installed: $(JIMINY_LOCK)
	$(PYTHON) -m venv $(JIMINY_VENV)
	$(JIMINY_VENV)/bin/python -m pip install --quiet --upgrade pip
	$(JIMINY_VENV)/bin/python -m pip install --quiet -r $(JIMINY_LOCK)
	touch $@

jiminy: $(JIMINY_VENV)/.installed

# Jiminy beside Drake (exotools crosscheck): the sliding block, a sole's landing, and the gaits
# of the committed library and of the one before the landing-carrying gaits, under one clock PD
CROSSCHECK = $(BIN)/exotools crosscheck --jobs 2 --jiminy-python $(JIMINY_VENV)/bin/python
crosscheck: install jiminy $(LIBRARY)
	$(CROSSCHECK) $(LIBRARY) --out results/crosscheck/library
	$(CROSSCHECK) results/landing_before/library.json --out results/crosscheck/landing_before

# what fells the runs that fall in the survival studies, on each library: the landing measures
# of `exotools gait landing` (ground truth, seeds 0-2, from rest) of the cases that fell in
# results/landing_speeds and results/landing_variants (the nominal library), in
# results/robust_speeds and results/robust_variants (the robust one), and of the fast speeds on
# a library built with the derived torque reserve; into $(OUT)/falls (a run that deleted the
# committed records first would record a dirty tree), then copied to results/falls
FALL_PROBE = $(BIN)/exotools gait landing --seeds 0,1,2 --start rest --jobs 2
FALLS := results/falls
falls: install $(LIBRARY)
	rm -rf $(OUT)/falls
	$(FALL_PROBE) $(LIBRARY) --velocities 0.2,0.225,0.25 --duration 16 \
		--out $(OUT)/falls/fast_speeds
	$(FALL_PROBE) $(LIBRARY) --velocities 0.15 --duration 50 --pelvis-com-offset 0.10 \
		--out $(OUT)/falls/com_plus10
	$(FALL_PROBE) $(ROBUST_LIBRARY) --velocities 0.175,0.2,0.225,0.25 --duration 16 \
		--out $(OUT)/falls/robust_fast_speeds
	$(FALL_PROBE) $(ROBUST_LIBRARY) --velocities 0.15 --duration 50 --patient-mass 80 \
		--out $(OUT)/falls/robust_patient80
	$(FALL_PROBE) $(ROBUST_LIBRARY) --velocities 0.15 --duration 50 --push 30:0.1:400 \
		--out $(OUT)/falls/robust_push_plus400
	$(BIN)/exotools gait build $(LIBRARY_ARGS) --options gait_opt/effort_reserve.toml --jobs 2 \
		-o $(OUT)/falls/library_reserve.json
	$(FALL_PROBE) $(OUT)/falls/library_reserve.json --velocities 0.2,0.225,0.25 --duration 16 \
		--out $(OUT)/falls/fast_speeds_reserve
	rm -rf $(FALLS) && cp -r $(OUT)/falls $(FALLS)

# the robust library (gait_opt/robust.toml: every gait feasible for the paper's model variants
# too; docs/gait_optimization.md, "The robust library"), then the survival studies on it, judged
# against the same studies on $(LIBRARY) (results/landing_variants, results/landing_speeds)
ROBUST_LIBRARY := results/library_robust.json
robust: install
	mkdir -p $(OUT)
	$(BIN)/exotools gait build $(LIBRARY_ARGS) --robust --jobs 2 -o $(OUT)/library_robust.json
	$(BIN)/exotools gait check $(OUT)/library_robust.json
	cp $(OUT)/library_robust.json $(ROBUST_LIBRARY)
	$(BIN)/exotools study run studies/robust_variants.toml --jobs 2 --out $(OUT)/robust_variants
	$(BIN)/exotools study run studies/robust_speeds.toml --jobs 2 --out $(OUT)/robust_speeds
	$(BIN)/exotools study publish $(OUT)/robust_variants $(OUT)/robust_speeds --results results

# the browser tests open every HTML export in headless Chromium: as root (CI), install Debian's
# package when it is missing; otherwise they skip, unless CI=true (then they fail)
browser:
	@if ! command -v chromium >/dev/null 2>&1 && [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
		echo "installing Debian's chromium for the browser tests"; \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; \
	fi

# the suite on every core (pytest-xdist), a test file per worker so that each module's
# fixtures are built once; `pytest -m slow` runs the tests a benchmark covers
test: install browser
	$(BIN)/python -m pytest -q -n auto --dist loadfile

lint: install
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: install
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

# refresh the lock: a clean install of pyproject.toml's ranges in a fresh venv, frozen
# (ENVIRONMENT.md, "Pinned installs"); then `make install` reinstalls with it
lock:
	rm -rf $(OUT)/lock-venv
	$(PYTHON) -m venv $(OUT)/lock-venv
	$(OUT)/lock-venv/bin/python -m pip install --quiet --upgrade pip
	$(OUT)/lock-venv/bin/python -m pip install --quiet -e ".[dev]"
	{ echo "# exact versions of a clean install of pyproject.toml (make lock, $$(date -u +%F)," \
		"$$($(OUT)/lock-venv/bin/python -c 'import platform; print("Python", platform.python_version())'))"; \
		$(OUT)/lock-venv/bin/python -m pip freeze --all --exclude-editable | grep -v -E '^(pip|setuptools)=='; \
	} > $(LOCK).tmp && mv $(LOCK).tmp $(LOCK)
	rm -rf $(OUT)/lock-venv

clean:
	rm -rf $(VENV) $(JIMINY_VENV) $(OUT)
