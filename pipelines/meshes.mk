# pipelines/meshes.mk — the mesh variants: Poisson at each depth, the compact
# variant, and a per-vertex ambient-occlusion copy of every mesh.

# The mesh file of variant $(1), and what a rule must depend on to have it
# (a mesh the dataset ships, like the synthetic ground truth, is complete
# once the dataset is).
mesh_file = $(or $(MESH_FILE_$(1)),$(W)/meshes/$(1).ply)
mesh_dep = $(if $(MESH_FILE_$(1)),$(DATASET_STAMP),$(W)/meshes/$(1).ply)

POISSON_MESHES := $(foreach d,$(POISSON_DEPTHS),$(W)/meshes/p$(d).ply)
$(POISSON_MESHES): $(W)/meshes/p%.ply: $(DATASET_STAMP) $(BIN)/ml-poisson \
    $(call stage_options,poisson,$(POISSON_OPTIONS))
	@mkdir -p $(@D)
	$(BIN)/ml-poisson --input $(DATA)/dense/fused.ply --depth $* $(POISSON_OPTIONS) --threads $(THREADS) --quiet \
	  --report $(@:.ply=.json) --output $@

ifneq ($(COMPACT_BASE),)
$(W)/meshes/$(COMPACT_BASE)c.ply: $(call mesh_dep,$(COMPACT_BASE)) $(BIN)/ml-simplify \
    $(call stage_options,simplify,$(COMPACT_OPTIONS))
	@mkdir -p $(@D)
	$(BIN)/ml-simplify --input $(call mesh_file,$(COMPACT_BASE)) $(COMPACT_OPTIONS) --threads $(THREADS) --quiet \
	  --report $(@:.ply=.json) --output $@
endif

# Ambient occlusion per vertex (the `ao` render style).
AO_OPTIONS_FILE := $(call stage_options,ao,$(AO_OPTIONS))
define ao_rule
$(W)/meshes/$(1).ao.ply: $(call mesh_dep,$(1)) $(BIN)/ml-ao $(AO_OPTIONS_FILE)
	@mkdir -p $$(@D)
	$(BIN)/ml-ao --input $(call mesh_file,$(1)) $(AO_OPTIONS) --threads $(THREADS) --quiet --output $$@
endef
$(foreach m,$(MESHES),$(eval $(call ao_rule,$(m))))

MESH_TARGETS := $(foreach m,$(MESHES),$(call mesh_dep,$(m))) \
  $(foreach m,$(MESHES),$(if $(filter ao,$(or $(STYLES_$(m)),$(STYLES_DEFAULT))),$(W)/meshes/$(m).ao.ply))
