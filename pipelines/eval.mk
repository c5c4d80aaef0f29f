# pipelines/eval.mk — recall of every experiment against the ground truth
# (ml-eval), per query condition, and the per-experiment targets
# `results/<experiment>` a user types.

EVAL_OPTIONS_FILE := $(call stage_options,eval,$(THRESHOLDS))
$(W)/eval/%.json: $(W)/results/%.txt $(W)/conditions.txt $(BIN)/ml-eval $(EVAL_OPTIONS_FILE)
	@mkdir -p $(@D)
	$(RUN) $(BIN)/ml-eval --results $< --ground_truth $(DATA)/queries_gt.txt --by $(W)/conditions.txt \
	  --thresholds $(THRESHOLDS) --quiet --output $(@:.json=) > /dev/null

EVAL_TARGETS := $(foreach e,$(EXPERIMENTS),$(W)/eval/$(e).json)

# `make results/<experiment>`: run (or reuse) it and print its recall table.
define experiment_alias
.PHONY: results/$(1)
results/$(1): $(W)/eval/$(1).json
	@$(BIN)/ml-eval --results $(W)/results/$(1).txt --ground_truth $(DATA)/queries_gt.txt --by $(W)/conditions.txt \
	  --thresholds $(THRESHOLDS) --quiet
endef
$(foreach e,$(EXPERIMENTS),$(eval $(call experiment_alias,$(e))))
