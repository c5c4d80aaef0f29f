# pipelines/pipeline.mk — the experiment DAG: dataset -> meshes -> renders ->
# features / retrieval / matches -> localization -> evaluation -> report.
# Included by the top-level Makefile for the pipeline goals (make help).
include pipelines/common.mk
ifeq ($(wildcard pipelines/configs/$(DATASET).mk),)
$(error DATASET=$(DATASET): there is no pipelines/configs/$(DATASET).mk)
endif
include pipelines/configs/$(DATASET).mk
include pipelines/dataset.mk
include pipelines/meshes.mk
include pipelines/renders.mk
include pipelines/features.mk
include pipelines/localize.mk
include pipelines/eval.mk
include pipelines/report.mk

.PHONY: dataset meshes renders features localize eval report ablation experiments timings headline
dataset: $(DATASET_STAMP)
meshes: $(MESH_TARGETS)
renders: $(RENDER_TARGETS)
features: $(FEATURE_TARGETS)
localize: $(RESULT_TARGETS)
eval: $(EVAL_TARGETS)
report: $(REPORT_TARGETS)
ablation: report
experiments:
	@printf '%s\n' $(EXPERIMENTS)
# Per-stage wall and CPU times of every tool run logged in this work tree.
timings:
	@bash pipelines/stage_time.sh summary $(TIMINGS_LOG)
# Where the report is, and its headline table.
headline: $(HEADLINE_TABLE)
	@echo "report: $(REPORT_TARGETS:.md=.{md,csv}) and the plots $(R)_*.png"
	@echo
	@cat $(HEADLINE_TABLE)
