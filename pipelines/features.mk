# pipelines/features.mk — local features (hloc features.h5) of the queries,
# the database photos and every rendering; retrieval pairs; matches of each
# query to its retrieved database images, for every database source.
#
# A database "source" is `photo` (the real database photos) or
# `<mesh>_<style>` (renderings of that mesh in that style).

F := $(W)/features/$(FEATURE)
FEATURE_OPTIONS_FILE := $(call stage_options,features,$(FEATURE) $(FEATURE_OPTIONS))
feature_file = $(F)/$(1).h5

$(F)/query.h5: $(DATASET_STAMP) $(BIN)/ml-features $(FEATURE_OPTIONS_FILE)
	@mkdir -p $(@D)
	$(RUN) $(BIN)/ml-features --images $(DATA)/images --queries $(DATA)/queries.txt $(FEATURE_OPTIONS) \
	  --threads $(THREADS) --quiet --output $@

$(F)/photo.h5: $(DATASET_STAMP) $(BIN)/ml-features $(FEATURE_OPTIONS_FILE)
	@mkdir -p $(@D)
	$(RUN) $(BIN)/ml-features --images $(DATA)/images --model $(DATA)/sparse $(FEATURE_OPTIONS) \
	  --threads $(THREADS) --quiet --output $@

# Renderings are named <image name>.<style>.png inside their render folder;
# features are keyed by the database image name, like the photos'.
define render_features_rule
$(F)/$(1)_$(2).h5: $(call render_dir,$(1),$(2))/manifest.json $(BIN)/ml-features $(FEATURE_OPTIONS_FILE)
	@mkdir -p $$(@D)
	$$(RUN) $(BIN)/ml-features --images $(call render_dir,$(1),$(2)) --image_suffix .$(2).png --model $(DATA)/sparse \
	  $(FEATURE_OPTIONS) --threads $(THREADS) --quiet --output $$@
endef
$(foreach m,$(MESHES),$(foreach s,$(call styles_of,$(m)),$(eval $(call render_features_rule,$(m),$(s)))))

DB_SOURCES := photo $(foreach m,$(MESHES),$(foreach s,$(call styles_of,$(m)),$(m)_$(s)))

# ---- retrieval ----
ifeq ($(PAIRS_SOURCE),gt)
# ml-synth ranks 20 database images per query; localization takes the first TOP_K.
GT_PAIRS_K ?= 20
# A file of the dataset: rules depend on the dataset's stamp, not on it.
PAIRS_FILE := $(DATA)/pairs/gt_top$(GT_PAIRS_K).txt
PAIRS_DEP := $(DATASET_STAMP)
else
PAIRS_FILE := $(W)/pairs/top$(TOP_K).txt
PAIRS_DEP := $(PAIRS_FILE)
$(PAIRS_FILE): $(F)/photo.h5 $(F)/query.h5 $(BIN)/ml-retrieve $(call stage_options,retrieve,$(TOP_K) $(RETRIEVE_OPTIONS))
	@mkdir -p $(@D)
	$(RUN) $(BIN)/ml-retrieve --db_features $(F)/photo.h5 --query_features $(F)/query.h5 --num $(TOP_K) $(RETRIEVE_OPTIONS) \
	  --threads $(THREADS) --quiet --output $@
endif

# ---- matching: queries against each database source ----
MATCH_OPTIONS_FILE := $(call stage_options,match,$(MATCH_OPTIONS))
define match_rule
$(W)/matches/$(FEATURE)/$(1).h5: $(PAIRS_DEP) $(F)/query.h5 $(F)/$(1).h5 $(BIN)/ml-match $(MATCH_OPTIONS_FILE)
	@mkdir -p $$(@D)
	$$(RUN) $(BIN)/ml-match --pairs $(PAIRS_FILE) --features0 $(F)/query.h5 --features1 $(F)/$(1).h5 $(MATCH_OPTIONS) \
	  --threads $(THREADS) --quiet --output $$@
endef
$(foreach src,$(DB_SOURCES),$(eval $(call match_rule,$(src))))

FEATURE_TARGETS := $(F)/query.h5 $(foreach src,$(DB_SOURCES),$(F)/$(src).h5) $(PAIRS_DEP)
