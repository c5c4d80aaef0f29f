# pipelines/dataset.mk — the dataset in the canonical layout (DESIGN.md).
#
# A config with SYNTH_PRESET generates it with ml-synth (dataset.json is the
# file ml-synth writes last, so it marks a complete dataset); otherwise the
# dataset comes from `ml-data import` and is checked against its manifest.

ifneq ($(SYNTH_PRESET),)
DATASET_STAMP := $(DATA)/dataset.json
$(DATASET_STAMP): $(BIN)/ml-synth $(call stage_options,synth,$(SYNTH_PRESET) $(SYNTH_SEED) $(SYNTH_OPTIONS))
	$(RUN) $(BIN)/ml-synth --preset $(SYNTH_PRESET) --seed $(SYNTH_SEED) $(SYNTH_OPTIONS) --threads $(THREADS) --quiet --out $(DATA)
else
DATASET_STAMP := $(W)/dataset.verified
$(DATASET_STAMP): $(BIN)/ml-data $(MANIFEST)
	@mkdir -p $(@D)
	$(RUN) $(BIN)/ml-data verify --manifest $(MANIFEST) --root $(DATA) --fix-hints
	@date -u +%FT%TZ > $@.tmp && mv $@.tmp $@
endif

# "name condition" per query, from a component of the query names
# (query/day/... -> day) for ml-eval --by.
$(W)/conditions.txt: $(DATASET_STAMP)
	@mkdir -p $(@D)
	awk '!/^#/ && NF { n = split($$1, p, "/"); print $$1, ($(CONDITION_FIELD) <= n ? p[$(CONDITION_FIELD)] : "all") }' \
	  $(DATA)/queries.txt > $@.tmp && mv $@.tmp $@
