# pipelines/localize.mk — one localization run per experiment.
#
# An experiment is <mesh>_<source>_<feature>_<strategy>: database keypoints
# from `source` (photo, or a rendering style of the mesh) are matched to the
# query and lifted to 3D with the depth maps of `mesh`; `strategy` is
# I, M or T (individual / merged / triangulated 2D-3D matches), with _C
# (covisibility filtering) and _PA (position averaging) as the paper's
# Table 2 writes them.

LOCALIZE_OPTIONS_FILE := $(call stage_options,localize,$(LOCALIZE_OPTIONS))
strategy_flags = --strategy $(word 1,$(subst _, ,$(1))) \
  $(if $(filter C,$(subst _, ,$(1))),--covisibility) $(if $(filter PA,$(subst _, ,$(1))),--position_averaging)
db_source = $(if $(filter photo,$(2)),photo,$(1)_$(2))

# How an experiment lifts database keypoints to 3D: with the depth maps of
# its mesh, or (mesh "sfm") with the points of the SfM baseline's model.
lifting_deps = $(if $(filter sfm,$(1)),$(W)/sfm/report.json,$(call render_dir,$(1),depth)/manifest.json)
lifting_flags = $(if $(filter sfm,$(1)),--lifting sfm --model $(W)/sfm/model,\
  --lifting depth --depth_dir $(call render_dir,$(1),depth) --model $(DATA)/sparse)

# $(1) mesh (or sfm), $(2) photo or style, $(3) strategy.
define localize_rule
$(W)/results/$(1)_$(2)_$(FEATURE)_$(3).txt: $(W)/matches/$(FEATURE)/$(call db_source,$(1),$(2)).h5 \
    $(F)/query.h5 $(F)/$(call db_source,$(1),$(2)).h5 $(PAIRS_DEP) $(call lifting_deps,$(1)) \
    $(BIN)/ml-localize $(LOCALIZE_OPTIONS_FILE)
	@mkdir -p $$(@D)
	$$(RUN) $(BIN)/ml-localize --queries $(DATA)/queries.txt --pairs $(PAIRS_FILE) \
	  --query_features $(F)/query.h5 --db_features $(F)/$(call db_source,$(1),$(2)).h5 \
	  --matches $(W)/matches/$(FEATURE)/$(call db_source,$(1),$(2)).h5 \
	  $(call lifting_flags,$(1)) $(call strategy_flags,$(3)) $(LOCALIZE_OPTIONS) \
	  --threads $(THREADS) --quiet --output $$@
endef

# The SfM baseline: the database photos' features triangulated by COLMAP
# with the known poses (ml-sfm).
$(W)/sfm/report.json: $(F)/photo.h5 $(DATASET_STAMP) $(BIN)/ml-sfm $(call stage_options,sfm,$(SFM_OPTIONS))
	@mkdir -p $(W)
	$(RUN) $(BIN)/ml-sfm --model $(DATA)/sparse --features $(F)/photo.h5 --images $(DATA)/images $(SFM_OPTIONS) \
	  --threads $(THREADS) --quiet --output $(W)/sfm

# The grid: Table 2 (strategies, real photos, depth of TABLE2_MESH), Table 3
# (real photos lifted with the depth of each of TABLE3_MESHES, the level of
# detail, with TABLE3_STRATEGY) and Table 4 (the real photos and every
# rendering style of every mesh that has styles, TABLE4_STRATEGY).
TABLE2_EXPERIMENTS := $(foreach s,$(TABLE2_STRATEGIES),$(TABLE2_MESH)_photo_$(FEATURE)_$(s)) \
  $(if $(TABLE2_SFM_STRATEGY),sfm_photo_$(FEATURE)_$(TABLE2_SFM_STRATEGY))
TABLE3_EXPERIMENTS := $(foreach m,$(TABLE3_MESHES),$(m)_photo_$(FEATURE)_$(TABLE3_STRATEGY))
TABLE4_MESHES := $(foreach m,$(MESHES),$(if $(call styles_of,$(m)),$(m)))
TABLE4_EXPERIMENTS := $(foreach m,$(TABLE4_MESHES),$(foreach src,photo $(call styles_of,$(m)),$(m)_$(src)_$(FEATURE)_$(TABLE4_STRATEGY)))
EXPERIMENTS := $(sort $(TABLE2_EXPERIMENTS) $(TABLE3_EXPERIMENTS) $(TABLE4_EXPERIMENTS))

# Mesh names and styles contain no '_', so an experiment name splits back
# into mesh, source, feature and strategy.
exp_words = $(subst _, ,$(1))
exp_strategy = $(subst $(space),_,$(wordlist 4,99,$(call exp_words,$(1))))
$(foreach e,$(EXPERIMENTS),$(eval $(call localize_rule,$(word 1,$(call exp_words,$(e))),$(word 2,$(call exp_words,$(e))),$(call exp_strategy,$(e)))))

RESULT_TARGETS := $(foreach e,$(EXPERIMENTS),$(W)/results/$(e).txt)
