# pipelines/common.mk — shared definitions of the experiment DAG.
#
# Every stage is a real file target whose prerequisites are the tool binary,
# its inputs, and the options file of that stage (below). Tools write their
# outputs atomically and record tool version, options and input hashes in an
# `<output>.options.json` sidecar, so every result traces to what made it.

# The dataset config (pipelines/configs/$(DATASET).mk) names the data and
# the experiment grid; WORK_ROOT holds everything generated.
DATASET ?= synth
WORK_ROOT ?= work
W := $(WORK_ROOT)/$(DATASET)
REPORT_DIR := $(WORK_ROOT)/report
BIN := $(abspath $(BUILD_DIR))/bin
THREADS ?= $(shell nproc)

# Every tool run goes through stage_time.sh, which appends "tool target
# wall_s cpu_s status" to TIMINGS_LOG (`make timings` sums it per stage). The
# log is a record, not a target: nothing depends on it, and it is the only
# file of the work tree that holds wall times besides the tools' own JSON
# reports (meshes/*.json, renders/*/report.json, sfm/report.json) and Table 1.
TIMINGS_LOG := $(W)/timings.log
RUN = bash pipelines/stage_time.sh run $(TIMINGS_LOG) $@

# The render styles of mesh $(1): STYLES_<mesh> when the config sets it (an
# empty list: depth only, for meshes that only lift real photos), else
# STYLES_DEFAULT.
styles_of = $(if $(filter undefined,$(origin STYLES_$(1))),$(STYLES_DEFAULT),$(STYLES_$(1)))

# The report's file names: $(REPORT_DIR)/$(REPORT_NAME)_table<N>.md. A config
# with several grids (synth.mk: GRID=demo) names each grid's report.
REPORT_NAME ?= $(DATASET)

# A failed recipe removes its target, so nothing half-made passes as done.
.DELETE_ON_ERROR:

# Stage options files. $(call stage_options,NAME,TEXT) writes TEXT into
# $(W)/.options/NAME.txt only when it differs from what is there, and expands
# to that path: a target that lists it as a prerequisite reruns exactly when
# one of its stage's options changed, and no other stage's do. TEXT must not
# contain single quotes.
define stage_options
$(shell mkdir -p $(W)/.options && f='$(W)/.options/$(1).txt' && \
  if [ "$$(cat "$$f" 2>/dev/null)" != '$(strip $(2))' ]; then printf '%s\n' '$(strip $(2))' > "$$f"; fi && \
  echo "$$f")
endef

# Tools are prerequisites: a rebuilt tool reruns what it made. They are built
# by `make build` (make demo builds first); the DAG itself never compiles.
$(BIN)/ml-%:
	@echo "meshloc: $@ is missing: run 'make build' first" >&2; exit 1

empty :=
space := $(empty) $(empty)
comma := ,
