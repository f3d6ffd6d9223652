# Fresh machine: `make demo` or `make test`. Both create .venv with Python >= 3.12.
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
OUT    ?= out/paper_tumble

.PHONY: venv demo test bench clean model notebooks mutate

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
