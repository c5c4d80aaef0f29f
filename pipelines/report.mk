# pipelines/report.mk — the paper-style tables (Markdown + CSV) and plots
# (PNG, through gnuplot) under $(REPORT_DIR)/, named $(REPORT_NAME)_*:
#   table1  mesh statistics and render times per variant and style
#   table2  match strategies (I / M / T, C, PA) on real photos, + the SfM row
#   table3  mesh level of detail x feature (real photos, depth of each mesh)
#           + recall versus mesh size (table3_size.png)
#   table4  real photos vs rendering styles of each mesh
# Tables 2-4 come with the cumulative error curves of their experiments
# (table<N>_curves.png). Table 1 holds wall times (from the tools' JSON
# reports), so it differs from run to run; tables 2-4 and every plot are
# byte-identical whatever the run's parallelism or interruptions.
#
# Each table's rule depends on an options file holding its cell list, so a
# change of the grid rewrites it even when no input is newer.

R := $(REPORT_DIR)/$(REPORT_NAME)
row_label = $(subst _,+,$(1))

# $(1) table name, $(2) title, $(3) cell arguments, $(4) prerequisites,
# $(5) further ml-report arguments.
define report_rule
$(R)_$(1).md: $(4) $(BIN)/ml-report $(call stage_options,report_$(REPORT_NAME)_$(1),$(subst ',,$(2) $(3) $(5)))
	@mkdir -p $(REPORT_DIR)
	$$(RUN) $(BIN)/ml-report --title '$(2)' $(3) $(5) --quiet --output $(R)_$(1) > /dev/null
endef

# ---- Table 1 ----
TABLE1_MESH_ARGS := $(foreach m,$(MESHES),--mesh '$(m)|$(call mesh_file,$(m))|$(call mesh_report,$(m))')
TABLE1_RENDER_ARGS := $(foreach m,$(MESHES),$(foreach s,$(call render_styles_of,$(m)),\
  --render '$(m)|$(s)|$(call render_dir,$(m),$(s))'))
$(eval $(call report_rule,table1,$(DATASET): meshes and render times ($(MAX_SIDE) px; build and render wall times of this run),\
  $(TABLE1_MESH_ARGS) $(TABLE1_RENDER_ARGS),\
  $(foreach m,$(MESHES),$(call mesh_dep,$(m)) $(call mesh_report,$(m))) $(RENDER_TARGETS),))

# ---- Table 2 ----
TABLE2_CELLS := $(foreach s,$(TABLE2_STRATEGIES),--cell '$(call row_label,$(s))|photos|$(W)/eval/$(TABLE2_MESH)_photo_$(FEATURE)_$(s).json') \
  $(if $(TABLE2_SFM_STRATEGY),--cell 'SfM ($(call row_label,$(TABLE2_SFM_STRATEGY)))|photos|$(W)/eval/sfm_photo_$(FEATURE)_$(TABLE2_SFM_STRATEGY).json')
$(eval $(call report_rule,table2,$(DATASET): match strategies ($(FEATURE), real database photos, depth from $(TABLE2_MESH)),\
  $(TABLE2_CELLS),$(foreach e,$(TABLE2_EXPERIMENTS),$(W)/eval/$(e).json),--curves $(R)_table2_curves.png))

# ---- Table 3: one row per feature, one column per mesh ----
TABLE3_CELLS := $(foreach m,$(TABLE3_MESHES),--cell '$(FEATURE)|$(m)|$(W)/eval/$(m)_photo_$(FEATURE)_$(TABLE3_STRATEGY).json')
TABLE3_MESH_ARGS := $(foreach m,$(TABLE3_MESHES),--mesh '$(m)|$(call mesh_file,$(m))|')
$(eval $(call report_rule,table3,$(DATASET): mesh level of detail (real photos lifted with the depth of each mesh; $(call row_label,$(TABLE3_STRATEGY))),\
  $(TABLE3_CELLS),$(foreach e,$(TABLE3_EXPERIMENTS),$(W)/eval/$(e).json) $(foreach m,$(TABLE3_MESHES),$(call mesh_dep,$(m))),\
  $(TABLE3_MESH_ARGS) --curves $(R)_table3_curves.png --size_plot $(R)_table3_size.png))

# ---- Table 4: one row per mesh, the photos and each of its styles ----
TABLE4_CELLS := $(foreach m,$(TABLE4_MESHES),$(foreach src,photo $(call styles_of,$(m)),--cell '$(m)|$(src)|$(W)/eval/$(m)_$(src)_$(FEATURE)_$(TABLE4_STRATEGY).json'))
$(eval $(call report_rule,table4,$(DATASET): real photos vs renderings ($(FEATURE), $(call row_label,$(TABLE4_STRATEGY)), $(MAX_SIDE) px),\
  $(TABLE4_CELLS),$(foreach e,$(TABLE4_EXPERIMENTS),$(W)/eval/$(e).json),--curves $(R)_table4_curves.png))

REPORT_TARGETS := $(R)_table1.md $(R)_table2.md $(if $(TABLE3_MESHES),$(R)_table3.md) $(if $(TABLE4_MESHES),$(R)_table4.md)
# The table `make demo` ends with (and README.md shows).
HEADLINE_TABLE := $(R)_$(or $(HEADLINE),table2).md
