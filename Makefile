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
# what the nominal library is made of: it is rebuilt whenever one of them changed
GAIT_SOURCES := $(wildcard gait_opt/*.py gait_opt/*.toml exotools/gait/*.py exotools/model/*.py) \
	models/atalante.toml models/patient.toml

.PHONY: demo talos reproduce beside stability browser test lint format install clean

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -c 'import sys; sys.exit("exotools needs Python 3.11 or newer" if sys.version_info < (3, 11) else 0)'
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $@

install: $(BIN)/.installed

demo: install
	mkdir -p $(OUT)
	$(BIN)/exotools model build -o $(OUT)/model.urdf
	$(BIN)/exotools model show -o $(OUT)/model.html
	$(BIN)/exotools gait build --velocities 0.10:0.20:0.05 -o $(OUT)/demo_library.json
	$(BIN)/exotools gait plot $(OUT)/demo_library.json --velocity 0.15 -o $(OUT)/gait.png
	$(BIN)/exotools simulate --library $(OUT)/demo_library.json --velocity 0.15 --duration 50 \
		--regulator adaptive --estimator inekf --push 30:0.1:-200 --html --out $(OUT)/demo_run

talos: install
	mkdir -p $(OUT)
	$(BIN)/exotools model show --robot models/talos.toml -o $(OUT)/talos.html
	$(BIN)/exotools gait build --robot models/talos.toml --velocities 0.05:0.25:0.05 --jobs 2 \
		-o $(OUT)/talos_library.json
	$(BIN)/exotools gait check $(OUT)/talos_library.json
	$(BIN)/exotools simulate --robot models/talos.toml --library $(OUT)/talos_library.json \
		--velocity 0.15 --duration 30 --regulator adaptive --profile extended --html \
		--out $(OUT)/talos_walk

# the nominal library every study walks (docs/gait_optimization.md), rebuilt from scratch when
# the code or options that make it changed (its created_by names the commit that built it)
$(OUT)/library.json: $(GAIT_SOURCES) | install
	mkdir -p $(OUT)
	rm -f $@
	$(BIN)/exotools gait build --velocities 0.05:0.25:0.025 --jobs 2 -o $@

# every paper study (resumable: finished cases are kept), then results/ and docs/reproduction.md
reproduce: install $(OUT)/library.json
	date -u +"reproduce started %FT%TZ at commit $$(git rev-parse --short HEAD)" > $(OUT)/reproduce.log
	for s in $(PAPER_STUDIES); do \
		$(BIN)/exotools study run studies/$$s.toml --jobs 2 --out $(OUT)/reproduce/$$s || exit 1; \
	done
	$(BIN)/exotools study publish $(addprefix $(OUT)/reproduce/,$(PAPER_STUDIES)) --results results
	$(BIN)/exotools study page studies/claims.toml --results results --page docs/reproduction.md
	date -u +"reproduce finished %FT%TZ" >> $(OUT)/reproduce.log

# the paper's scenarios beside the paper's rows: the extended profile, and the rigid plant
BESIDE_STUDIES := extended_profile rigid_plant
beside: install $(OUT)/library.json
	for s in $(BESIDE_STUDIES); do \
		$(BIN)/exotools study run studies/$$s.toml --jobs 2 --out $(OUT)/reproduce/$$s || exit 1; \
	done
	$(BIN)/exotools study publish $(addprefix $(OUT)/reproduce/,$(BESIDE_STUDIES)) --results results
	$(BIN)/exotools study page studies/claims.toml --results results --page docs/reproduction.md

# each gait's return-map multipliers (docs/stability.md): the nominal device without and with
# the lateral regulator and the rigid plant, stored in a copy of the library; at 0.1 m/s also
# the device on the rigid plant's contact (what makes the device's map rough) and both plants
# at half the time step (the step's convergence check); then results/stability
stability: install $(OUT)/library.json
	$(BIN)/exotools gait stability $(OUT)/library.json --plant device --regulator none --jobs 2 \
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

# the browser tests open every HTML export in headless Chromium: as root (CI), install Debian's
# package when it is missing; otherwise they skip, unless CI=true (then they fail)
browser:
	@if ! command -v chromium >/dev/null 2>&1 && [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
		echo "installing Debian's chromium for the browser tests"; \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; \
	fi

test: install browser
	$(BIN)/python -m pytest -q

lint: install
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: install
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) $(OUT)
