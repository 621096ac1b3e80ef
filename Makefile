# `make demo` and `make test` each do all set-up first (scripts/setup.sh, once per change of
# pyproject.toml), then run the main job on the bundled recording, or the tests.
VENV := .venv
STAMP := $(VENV)/.installed

.PHONY: setup demo test

setup: $(STAMP)

$(STAMP): pyproject.toml scripts/setup.sh
	bash scripts/setup.sh
	touch $@

demo: $(STAMP)
	$(VENV)/bin/voodoo track recordings/demo.mcap -o out/demo

test: $(STAMP)
	$(VENV)/bin/python -m pytest -q
