# skelsph: `make report` runs the validation suite and writes reports/; `make test` runs the tests.
# Both create .venv and install the project (with test extras) on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: report test lint install clean docs

$(STAMP): pyproject.toml
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[all,test]'
	touch $(STAMP)

install: $(STAMP)

report: $(STAMP)
	$(BIN)/skelsph report --tier coarse --out reports/latest; rc=$$?; \
	if [ $$rc -eq 1 ]; then echo "make report: the page is written; a case failed its gates (listed above and at the top of reports/latest/index.html)"; \
	elif [ $$rc -ne 0 ]; then exit $$rc; fi

lint: $(STAMP)
	$(BIN)/lint-imports --no-cache

test: lint
	$(BIN)/python -m pytest -n auto --dist loadgroup --durations=30

docs: $(STAMP)
	$(BIN)/mkdocs build --strict --quiet  # its hook (docs/hooks.py) writes the generated pages

clean:
	rm -rf $(VENV) reports/latest
