# meshloc — top-level entry points. `make help` lists them.
#
#   make deps    install every Debian package the build, tests and pipeline need
#   make build   configure (Release, Ninja, ccache) and build everything
#   make test    deps + build + test data + every test (CTest summary)
#   make bench   build and run the benchmarks (prints tables)
#   make format  reformat the sources with clang-format
#   make install install libraries, headers, tools and the CMake package (PREFIX)

BUILD_DIR ?= build
BUILD_TYPE ?= Release
PREFIX ?= /usr/local
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?=

# ccache keys on paths relative to the checkout, so clones in other folders
# (CI's clean clone) reuse the objects a previous build compiled.
export CCACHE_BASEDIR := $(CURDIR)
export CCACHE_NOHASHDIR := true

SOURCE_DIRS := libmesh librender libsynth libloc tools tests bench
FORMAT_FILES = $(shell git ls-files -- $(addsuffix /*.h,$(SOURCE_DIRS)) $(addsuffix /*.cc,$(SOURCE_DIRS)) 2>/dev/null)

.PHONY: help deps configure build test test-data bench format format-check tidy install clean demo

# The experiment DAG is read only for its own goals, so that `make test` and
# friends never touch the work tree (its stage option files are written when
# the DAG is read).
DATASET ?= synth
WORK_ROOT ?= work
PIPELINE_GOALS := dataset meshes renders features localize eval report ablation experiments timings headline
ifneq ($(filter $(PIPELINE_GOALS) results/% $(WORK_ROOT)/% data/%,$(MAKECMDGOALS)),)
include pipelines/pipeline.mk
endif

help:
	@echo "meshloc targets:"
	@echo "  make deps          install the Debian packages meshloc needs (root or sudo; idempotent)"
	@echo "  make build         configure and build libraries, tools, tests and benchmarks in $(BUILD_DIR)/"
	@echo "  make test          deps + build + fetch test data + run every test (CTest summary)"
	@echo "  make bench         run the benchmarks (PLY throughput, ...) and print their tables"
	@echo "  make format        clang-format every source file in place"
	@echo "  make format-check  fail if any source file is not clang-formatted"
	@echo "  make tidy          clang-tidy (.clang-tidy: bugprone, performance, concurrency) over the libraries and tools"
	@echo "  make install       install into PREFIX=$(PREFIX) (find_package(meshloc) works from there)"
	@echo "  make clean         remove $(BUILD_DIR)/"
	@echo ""
	@echo "experiment pipeline (pipelines/, DATASET=$(DATASET): pipelines/configs/$(DATASET).mk; outputs under $(WORK_ROOT)/$(DATASET)/):"
	@echo "  make demo          build, synthesize the default dataset, run the demo grid (< 15 min on 2 cores), print times and Table 2"
	@echo "  make dataset       the dataset: ml-synth for synthetic configs, else ml-data verify of the imported layout"
	@echo "  make meshes        the mesh variants: Poisson per depth, the compact mesh, its textured copy, AO copies"
	@echo "  make renders       depth maps and styled renderings of every database image (the render cache)"
	@echo "  make features      features of queries, photos and renderings; retrieval pairs"
	@echo "  make localize      every experiment of the grid (results/*.txt + per-query JSON logs)"
	@echo "  make eval          recall of every experiment per query condition"
	@echo "  make report        the paper's Tables 1-4 in $(WORK_ROOT)/report/ (Markdown + CSV) and plots (PNG, gnuplot)"
	@echo "  make ablation      the full grid: everything up to the report (GRID=demo: the demo's smaller grid)"
	@echo "  make experiments   list the experiments of the grid; make results/<experiment> runs one and prints it"
	@echo "  make timings       per-stage wall and CPU times of the tool runs logged in $(WORK_ROOT)/$(DATASET)/timings.log"
	@echo "  make headline      where the report is, and its headline table"

deps:
	@bash scripts/install_deps.sh

$(BUILD_DIR)/build.ninja: CMakeLists.txt
	cmake -S . -B $(BUILD_DIR) -G Ninja -DCMAKE_BUILD_TYPE=$(BUILD_TYPE) -DCMAKE_INSTALL_PREFIX=$(PREFIX) $(CMAKE_FLAGS)

configure: $(BUILD_DIR)/build.ninja

build: configure
	cmake --build $(BUILD_DIR) -j $(JOBS)

test-data:
	@bash scripts/fetch_test_data.sh $(BUILD_DIR)/testdata

test: deps
	$(MAKE) build
	$(MAKE) test-data
	$(MAKE) format-check
	ctest --test-dir $(BUILD_DIR) --output-on-failure -j $(JOBS)

bench: build
	@bash scripts/run_benchmarks.sh $(BUILD_DIR)

format:
	clang-format -i $(FORMAT_FILES)

format-check:
	@clang-format --dry-run -Werror $(FORMAT_FILES) && echo "format-check: $(words $(FORMAT_FILES)) files clean"

# clang-tidy 14 does not know GCC-only warning flags (-Wno-restrict).
tidy: build
	run-clang-tidy -p $(BUILD_DIR) -j $(JOBS) -quiet -extra-arg=-Wno-unknown-warning-option \
	  '$(CURDIR)/(libmesh|librender|libsynth|libloc|tools)/.*\.cc$$'

install: build
	cmake --install $(BUILD_DIR)

clean:
	rm -rf $(BUILD_DIR)

# Builds the tools, then runs the demo grid (pipelines/configs/synth.mk,
# GRID=demo) on the default synthetic dataset with DEMO_JOBS jobs of
# DEMO_THREADS threads, and prints the per-stage times, where the report is
# and its headline table. A second `make demo` rebuilds and reruns nothing.
DEMO_JOBS ?= 2
DEMO_THREADS ?= 2
demo: deps
	@mkdir -p $(WORK_ROOT)/synth; start=$$(date +%s); $(MAKE) --no-print-directory build && \
	  echo "demo: build $$(( $$(date +%s) - start )) s" > $(WORK_ROOT)/synth/demo_time.txt
	@rm -f $(WORK_ROOT)/synth/timings.log
	@start=$$(date +%s); \
	  $(MAKE) --no-print-directory DATASET=synth GRID=demo THREADS=$(DEMO_THREADS) -j$(DEMO_JOBS) ablation && \
	  echo "demo: grid $$(( $$(date +%s) - start )) s (-j$(DEMO_JOBS), THREADS=$(DEMO_THREADS))" >> $(WORK_ROOT)/synth/demo_time.txt
	@echo; echo "== stage times (work/synth/timings.log)"
	@$(MAKE) --no-print-directory DATASET=synth GRID=demo timings
	@echo; $(MAKE) --no-print-directory DATASET=synth GRID=demo headline
	@echo; cat $(WORK_ROOT)/synth/demo_time.txt
