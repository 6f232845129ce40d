# hexatlas: the two set-up commands are `make atlas` (main job) and `make test` (tests).
PYTHON ?= python3
PIP ?= $(PYTHON) -m pip
JOBS ?= 2
STAMP := .install.stamp

.PHONY: install test atlas sweep bench figures clean

$(STAMP): pyproject.toml
	$(PIP) install -q -e ".[test,dask]"
	@touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(PYTHON) -m pytest -q

atlas: $(STAMP)
	hexatlas atlas --jobs $(JOBS)

figures: $(STAMP)
	hexatlas figures atlas_specs/figures.toml --out outputs/figures

clean:
	rm -rf $(STAMP) build *.egg-info .pytest_cache
