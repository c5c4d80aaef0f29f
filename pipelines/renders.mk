# pipelines/renders.mk — the render cache: depth maps and styled renderings
# of every database image, one folder per (mesh, style, max side), each with
# ml-render's manifest (the folder's "done" file: it lists every product with
# its input key and file hash).

render_dir = $(W)/renders/$(1)/$(2)_$(MAX_SIDE)
RENDER_OPTIONS_FILE := $(call stage_options,render,$(MAX_SIDE) $(RENDER_OPTIONS))

# $(1) mesh, $(2) style; the ao style renders the mesh's AO copy.
define render_rule
$(call render_dir,$(1),$(2))/manifest.json: \
    $(if $(filter ao,$(2)),$(W)/meshes/$(1).ao.ply,$(call mesh_dep,$(1))) $(DATASET_STAMP) $(BIN)/ml-render \
    $(RENDER_OPTIONS_FILE)
	$$(RUN) $(BIN)/ml-render --mesh $(if $(filter ao,$(2)),$(W)/meshes/$(1).ao.ply,$(call mesh_file,$(1))) \
	  --model $(DATA)/sparse --styles $(2) --max_side $(MAX_SIDE) $(RENDER_OPTIONS) --threads $(THREADS) --quiet \
	  --output $$(@D)
endef
render_styles_of = depth $(call styles_of,$(1))
$(foreach m,$(MESHES),$(foreach s,$(call render_styles_of,$(m)),$(eval $(call render_rule,$(m),$(s)))))

RENDER_TARGETS := $(foreach m,$(MESHES),$(foreach s,$(call render_styles_of,$(m)),$(call render_dir,$(m),$(s))/manifest.json))
