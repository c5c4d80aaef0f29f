# pipelines/report.mk — the paper-style tables (Markdown + CSV) under
# $(WORK_ROOT)/report/, from the evaluations of the grid.

row_label = $(subst _,+,$(1))
# Each cell is its own --cell argument; labels may hold spaces.
TABLE2_CELLS := $(foreach s,$(TABLE2_STRATEGIES),--cell '$(call row_label,$(s))|photos|$(W)/eval/$(TABLE2_MESH)_photo_$(FEATURE)_$(s).json') \
  $(if $(TABLE2_SFM_STRATEGY),--cell 'SfM ($(call row_label,$(TABLE2_SFM_STRATEGY)))|photos|$(W)/eval/sfm_photo_$(FEATURE)_$(TABLE2_SFM_STRATEGY).json')
TABLE4_CELLS := $(foreach m,$(MESHES),$(foreach src,photo $(call styles_of,$(m)),--cell '$(m)|$(src)|$(W)/eval/$(m)_$(src)_$(FEATURE)_$(TABLE4_STRATEGY).json'))

$(REPORT_DIR)/$(DATASET)_table2.md: $(foreach e,$(TABLE2_EXPERIMENTS),$(W)/eval/$(e).json) $(BIN)/ml-report
	@mkdir -p $(@D)
	$(BIN)/ml-report --title '$(DATASET): match strategies ($(FEATURE), real database photos, depth from $(TABLE2_MESH))' \
	  $(TABLE2_CELLS) --quiet --output $(@:.md=) > /dev/null

$(REPORT_DIR)/$(DATASET)_table4.md: $(foreach e,$(TABLE4_EXPERIMENTS),$(W)/eval/$(e).json) $(BIN)/ml-report
	@mkdir -p $(@D)
	$(BIN)/ml-report --title '$(DATASET): real photos vs renderings ($(FEATURE), $(call row_label,$(TABLE4_STRATEGY)), $(MAX_SIDE) px)' \
	  $(TABLE4_CELLS) --quiet --output $(@:.md=) > /dev/null

REPORT_TARGETS := $(REPORT_DIR)/$(DATASET)_table2.md $(REPORT_DIR)/$(DATASET)_table4.md
