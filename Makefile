# Fresh machine: `make demo` or `make test`. Both create .venv with Python >= 3.12.
# `make docs` builds the documentation site into out/site/ (CI runs `make test docs`).
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
OUT    ?= out/paper_tumble

.PHONY: venv demo test bench clean model notebooks mutate docs docs-serve

venv: $(STAMP)

$(STAMP): pyproject.toml
	@bash .ci/make-venv $(VENV)
	$(PY) -m pip install --quiet -e '.[test,dask]'
	@touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/cobra-drake simulate scenarios/paper_tumble.yaml --out $(OUT) --overwrite
	@echo "Outputs of the paper's tumbling scenario are in $(OUT)/"

test: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(PY) -m pytest -q

# Executed copies of every notebook, with their figures, as .ipynb and .html in
# out/notebooks/ (what they write goes to out/notebooks/<name>/); `jupyter lab` to edit.
notebooks: $(STAMP)
	$(PY) -m pip install --quiet -e '.[notebook]'
	COBRA_DRAKE_OUT=$(CURDIR)/out/notebooks $(PY) -m jupyter nbconvert --to notebook \
	  --execute --ExecutePreprocessor.timeout=1800 --output-dir out/notebooks notebooks/*.ipynb
	$(PY) -m jupyter nbconvert --to html --output-dir out/notebooks out/notebooks/*.ipynb
	@echo "Executed notebooks (.ipynb, .html) are in out/notebooks/"

# The documentation site (mkdocs.yml) in out/site/, built --strict, then checked in headless
# Chromium (tests/test_site.py). It renders the executed notebooks that `make test` or
# `make notebooks` left in out/ (executing, on short settings, any without a current copy)
# and embeds the paper scenario's recording (run here if `make demo` has not).
DOCS_STAMP := $(VENV)/.installed-docs
DOCS_RECORDING := out/paper_tumble/recording.html

$(DOCS_STAMP): $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,dask,docs]'
	@touch $(DOCS_STAMP)

$(DOCS_RECORDING): | $(STAMP)
	$(VENV)/bin/cobra-drake simulate scenarios/paper_tumble.yaml --out out/paper_tumble \
	  --overwrite --quiet

docs: $(DOCS_STAMP) $(DOCS_RECORDING)
	$(PY) tools/notebook_copies.py
	NO_MKDOCS_2_WARNING=1 $(PY) -m mkdocs build --strict
	$(PY) -m pytest -q -m site tests/test_site.py
	@echo "The site is in out/site/ (make docs-serve to browse it)"

docs-serve: $(DOCS_STAMP) $(DOCS_RECORDING)
	$(PY) tools/notebook_copies.py
	NO_MKDOCS_2_WARNING=1 $(PY) -m mkdocs serve

bench: $(STAMP)
	$(PY) -m pip install --quiet -e '.[bench]'
	$(PY) benchmarks/run_all.py

# Mutation testing of the physics core against the fast physics tests (about an hour on
# 2 cores): writes benchmarks/results/mutation.json with every surviving mutant.
mutate: $(STAMP)
	$(PY) -m pip install --quiet -e '.[mutate]'
	$(PY) benchmarks/mutation.py

# The packaged copy (package data, resolved as package://cobra_drake/...) and the user-facing copy.
model: $(STAMP)
	$(VENV)/bin/cobra-drake model --out cobra_drake/models/sdf/cobra.sdf
	$(VENV)/bin/cobra-drake model --out models/sdf/cobra.sdf

clean:
	rm -rf $(VENV) out
