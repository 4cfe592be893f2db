# agvfleet — `make test` and `make study` work as the first command on a fresh clone:
# they find a Python >= 3.12, create .venv and install the project into it.
SHELL := /bin/bash
VENV := .venv
VPY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
FULL ?=
OUT ?= results
JOBS ?= 2
SCENARIO ?=

# An interpreter >= 3.12: $(PYTHON) if given, else the first of these that qualifies, the newest
# first (3.13 runs the warehouse benchmark 3-9 % faster than 3.12, with byte-identical outputs).
PY_MINORS := 19 18 17 16 15 14 13 12
PY_CANDIDATES := $(PYTHON) $(foreach m,$(PY_MINORS),python3.$(m)) python3 \
	$(foreach m,$(PY_MINORS),$(sort $(wildcard $(HOME)/.pyenv/versions/3.$(m).*/bin/python3 \
	  /root/.pyenv/versions/3.$(m).*/bin/python3)) $(wildcard /usr/local/bin/python3.$(m) /usr/bin/python3.$(m)))
FIND_PY := for p in $(PY_CANDIDATES); do \
	  command -v $$p >/dev/null 2>&1 || [ -x "$$p" ] || continue; \
	  if $$p -c 'import sys; sys.exit(0 if sys.version_info >= (3, 12) else 1)' 2>/dev/null; then echo $$p; break; fi; \
	done

.PHONY: install test study exp1 table1 table2 exp3 exp4 bench figures serve clean help

help:
	@echo "make test    - install into .venv and run the test suite"
	@echo "make study   - run every experiment into results/ (FULL=1 for full size)"
	@echo "make exp1 | table1 | exp3 | exp4 - one experiment"
	@echo "make bench   - benchmarks (estimators, simulation, decisions, the live page, the soak)"
	@echo "make serve   - the live page (agvfleet serve) at http://127.0.0.1:8765/"
	@echo "make figures - the README's pictures in docs/ (page screenshot, replay frame, timeline)"

$(STAMP): pyproject.toml
	@if [ -n "$(PYTHON)" ] && ! $(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 12) else 1)' 2>/dev/null; then \
	  echo "error: PYTHON=$(PYTHON) is not a Python >= 3.12 (Mesa 3.5 needs one)." >&2; exit 1; fi
	@py=$$($(FIND_PY)); \
	if [ -z "$$py" ]; then \
	  echo "error: agvfleet needs Python >= 3.12 (Mesa 3.5); none found. Install one or run 'make PYTHON=/path/to/python3.12'." >&2; exit 1; fi; \
	if [ -x $(VPY) ] && ! $(VPY) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 12) else 1)' 2>/dev/null; then \
	  echo "error: $(VENV) was made with $$($(VPY) -V 2>&1), agvfleet needs Python >= 3.12: remove $(VENV) (rm -rf $(VENV)) and run make again." >&2; exit 1; fi; \
	if [ ! -x $(VPY) ]; then echo "creating $(VENV) with $$py"; $$py -m venv $(VENV); fi
	$(VPY) -m pip install -q --upgrade pip
	$(VPY) -m pip install -q -e '.[test]'
	@touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(VPY) -m pytest -n $(JOBS) --dist loadgroup tests

exp1: $(STAMP)
	$(VENV)/bin/agvfleet experiment estimators --out $(OUT) $(if $(FULL),--full)

table1: $(STAMP)
	$(VENV)/bin/agvfleet experiment costs --out $(OUT) $(if $(FULL),--full)

table2: table1

exp3: $(STAMP)
	$(VENV)/bin/agvfleet experiment policies --out $(OUT) $(if $(FULL),--full)

exp4: $(STAMP)
	$(VENV)/bin/agvfleet experiment disruption --out $(OUT) $(if $(FULL),--full)

study: $(STAMP)
	$(VENV)/bin/agvfleet experiment all --out $(OUT) $(if $(FULL),--full)

bench: $(STAMP)
	$(VPY) benchmarks/run_all.py

serve: $(STAMP)
	$(VENV)/bin/agvfleet serve $(SCENARIO)

# The README's pictures: a run of grid-small, a frame of its replay and its timeline, and a
# screenshot of the live page taken by the browser test (needs chromium: apt-get install chromium).
figures: $(STAMP)
	@mkdir -p docs build
	$(VENV)/bin/agvfleet scenario grid-small > build/grid-small.yaml
	$(VENV)/bin/agvfleet run build/grid-small.yaml --until 900 --out build/figures-run
	$(VENV)/bin/agvfleet replay build/figures-run --out docs/replay-frame.png --at 450
	$(VENV)/bin/agvfleet replay build/figures-run --out docs/replay.html --speed 30
	cp build/figures-run/timeline.png docs/timeline.png
	AGVFLEET_SCREENSHOT=docs/page.png $(VPY) -m pytest -q -rs -p no:xdist tests/test_page.py -k live_page

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
