# Two commands do all the set-up on a fresh machine:
#   make lab   - serve the lab on http://127.0.0.1:8050
#   make test  - lint, types, layer contracts and every test (browser tests included)
PY      := .venv/bin/python
STAMP   := .venv/.installed
CHROME  := /usr/bin/chromium

.PHONY: lab test bench lint chromium clean

$(STAMP): pyproject.toml setup.py src/photogeom/parallelogram/_direct.c
	test -x $(PY) || python3 -m venv .venv
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

chromium:
	@test -x $(CHROME) || (apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium fonts-dejavu-core)

lab: $(STAMP)
	.venv/bin/photogeom lab --host 127.0.0.1 --port 8050

lint: $(STAMP)
	.venv/bin/ruff check .
	.venv/bin/ruff format --check .
	.venv/bin/mypy
	.venv/bin/lint-imports

test: $(STAMP) chromium lint
	$(PY) -m pytest -q

bench: $(STAMP) chromium
	$(PY) benchmarks/run_all.py $(ONLY)

clean:
	rm -rf .venv build src/*.egg-info .pytest_cache .mypy_cache .ruff_cache
