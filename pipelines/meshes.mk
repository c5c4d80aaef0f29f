# pipelines/meshes.mk — the mesh variants: Poisson at each depth, the compact
# variant, its textured copy, and a per-vertex ambient-occlusion copy of every
# mesh that is rendered in the ao style.

# The mesh file of variant $(1), and what a rule must depend on to have it
# (a mesh the dataset ships, like the synthetic ground truth, is complete
# once the dataset is).
mesh_file = $(or $(MESH_FILE_$(1)),$(W)/meshes/$(1).ply)
mesh_dep = $(if $(MESH_FILE_$(1)),$(DATASET_STAMP),$(W)/meshes/$(1).ply)
# The build tool's JSON report (counts, timings) of a variant built here;
# empty for a mesh the dataset ships.
mesh_report = $(if $(MESH_FILE_$(1)),,$(W)/meshes/$(1).json)

# Each mesh rule makes the mesh and its report together (grouped targets), so
# a run killed between the two writes is redone rather than leaving a mesh
# without the report that Table 1 reads. `$@` is avoided in grouped recipes
# (it names whichever target triggered the rule).
define poisson_rule
$(W)/meshes/p$(1).ply $(W)/meshes/p$(1).json &: $(DATASET_STAMP) $(BIN)/ml-poisson $(POISSON_OPTIONS_FILE)
	@mkdir -p $(W)/meshes
	$$(RUN) $(BIN)/ml-poisson --input $(DATA)/dense/fused.ply --depth $(1) $(POISSON_OPTIONS) --threads $(THREADS) \
	  --quiet --report $(W)/meshes/p$(1).json --output $(W)/meshes/p$(1).ply
endef
POISSON_OPTIONS_FILE := $(call stage_options,poisson,$(POISSON_OPTIONS))
$(foreach d,$(POISSON_DEPTHS),$(eval $(call poisson_rule,$(d))))

# The compact variant (AC13-C analogue): "<base>c", simplified.
ifneq ($(COMPACT_BASE),)
$(W)/meshes/$(COMPACT_BASE)c.ply $(W)/meshes/$(COMPACT_BASE)c.json &: $(call mesh_dep,$(COMPACT_BASE)) \
    $(BIN)/ml-simplify $(call stage_options,simplify,$(COMPACT_OPTIONS))
	@mkdir -p $(W)/meshes
	$(RUN) $(BIN)/ml-simplify --input $(call mesh_file,$(COMPACT_BASE)) $(COMPACT_OPTIONS) --threads $(THREADS) --quiet \
	  --report $(W)/meshes/$(COMPACT_BASE)c.json --output $(W)/meshes/$(COMPACT_BASE)c.ply
endif

# The textured variant: "<base>t", the base mesh textured from the database
# photos (ml-texture; PLY with wedge UVs and <base>t_atlas<i>.png beside it).
# With TEXTURED_BASE = the compact mesh it is the paper's textured AC13-C.
ifneq ($(TEXTURED_BASE),)
$(W)/meshes/$(TEXTURED_BASE)t.ply $(W)/meshes/$(TEXTURED_BASE)t.json &: $(call mesh_dep,$(TEXTURED_BASE)) \
    $(DATASET_STAMP) $(BIN)/ml-texture $(call stage_options,texture,$(TEXTURE_OPTIONS))
	@mkdir -p $(W)/meshes
	$(RUN) $(BIN)/ml-texture --mesh $(call mesh_file,$(TEXTURED_BASE)) --model $(DATA)/sparse --images $(DATA)/images \
	  $(TEXTURE_OPTIONS) --threads $(THREADS) --quiet --report $(W)/meshes/$(TEXTURED_BASE)t.json \
	  --output $(W)/meshes/$(TEXTURED_BASE)t.ply
endif

# Ambient occlusion per vertex (the `ao` render style).
AO_OPTIONS_FILE := $(call stage_options,ao,$(AO_OPTIONS))
define ao_rule
$(W)/meshes/$(1).ao.ply: $(call mesh_dep,$(1)) $(BIN)/ml-ao $(AO_OPTIONS_FILE)
	@mkdir -p $$(@D)
	$$(RUN) $(BIN)/ml-ao --input $(call mesh_file,$(1)) $(AO_OPTIONS) --threads $(THREADS) --quiet --output $$@
endef
$(foreach m,$(MESHES),$(if $(filter ao,$(call styles_of,$(m))),$(eval $(call ao_rule,$(m)))))

MESH_TARGETS := $(foreach m,$(MESHES),$(call mesh_dep,$(m))) \
  $(foreach m,$(MESHES),$(if $(filter ao,$(call styles_of,$(m))),$(W)/meshes/$(m).ao.ply))
