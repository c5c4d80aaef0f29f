# The synthetic town square (ml-synth), the suite's default dataset: what
# `make demo` runs on. Scaled like Aachen's market square but about a tenth
# of its extent, so the AC13 / AC14 / AC15 analogues are Poisson depths
# 9 / 10 / 11 (cell sizes of a few centimetres, as depth 13 on Aachen).

DATA ?= data/synth
# Built by ml-synth; other datasets come from `ml-data import` instead.
SYNTH_PRESET ?= default
SYNTH_SEED ?= 1
SYNTH_OPTIONS ?=

# The benchmark's thresholds for ml-eval (position m, rotation deg).
THRESHOLDS := aachen
# Query conditions: the second component of the query names (query/day/...).
CONDITION_FIELD := 2

# ---- meshes ----
# Poisson variants "p<depth>" from dense/fused.ply; "gt" is the ground-truth
# textured scene the photos were rendered from (a synthetic-only upper bound).
POISSON_DEPTHS := 9 10 11
POISSON_OPTIONS := --trim 7 --point_weight 1 --samples_per_node 1.5 --color 32
# The compact variant (AC13-C analogue): the coarsest Poisson mesh simplified.
COMPACT_BASE := p9
COMPACT_OPTIONS := --ratio 0.1 --preserve_boundary
# The textured compact variant (the paper's textured AC13-C): p9c textured
# from the database photos (ml-texture may refine the faces it textures, so
# it has depth maps of its own).
TEXTURED_BASE := p9c
TEXTURE_OPTIONS := --max_texture_size 4096
MESHES := gt $(addprefix p,$(POISSON_DEPTHS)) $(COMPACT_BASE)c $(TEXTURED_BASE)t
MESH_FILE_gt := $(DATA)/gt/scene.ply
AO_OPTIONS := --rays 32

# ---- renders ----
MAX_SIDE := 800
RENDER_OPTIONS := --spp 4
# Styles per mesh; textured needs wedge UVs (the ground truth).
STYLES_DEFAULT := colored ao tricolor
STYLES_gt := textured colored ao tricolor
STYLES_p9ct := textured

# ---- features, retrieval, matching ----
FEATURE := sift
FEATURE_OPTIONS := --max_keypoints 4096 --max_side $(MAX_SIDE) --root_sift
TOP_K := 20
# "retrieval" (ml-retrieve, VLAD) or "gt" (the synthesizer's ground-truth overlap pairs).
PAIRS_SOURCE := retrieval
RETRIEVE_OPTIONS := --clusters 64
MATCH_OPTIONS := --ratio 0.8

# ---- localization ----
# The paper's settings for Aachen (Sec. 4): RANSAC threshold, PA extent/step.
LOCALIZE_OPTIONS := --top_k $(TOP_K) --max_error_px 12 --pa_half_extent 1 --pa_step 0.25 --seed 0

# ---- the experiment grid ----
# Table 2 (match strategies) on real photos lifted with the depth of this mesh.
TABLE2_MESH := p9
TABLE2_STRATEGIES := I I_C I_PA I_C_PA M_PA M_C_PA T_PA T_C_PA
# The SfM baseline's row (ml-sfm, then lifting from its points3D).
SFM_OPTIONS := --pairs_per_image 20
TABLE2_SFM_STRATEGY := I_PA
# Table 3 (mesh level of detail): real photos lifted with each mesh's depth,
# coarsest first.
TABLE3_MESHES := p9c p9 p10 p11 gt
TABLE3_STRATEGY := I_PA
# Table 4 (photos vs renderings of every mesh) with this strategy.
TABLE4_STRATEGY := I_PA
# The table `make demo` prints at its end.
HEADLINE := table2

# ---- the demo grid (make demo: GRID=demo) ----
# The full grid above is `make ablation` (17 database sources, 30-40 min on 2
# cores). The demo keeps every table and every mesh variant but p11 (the
# AC15 analogue: 7.4 M triangles, about 6 min of Poisson on this machine
# alone), and renders, matches and localizes four (mesh, style) cells:
# textured (the ground truth, the upper bound; p9ct, the textured AC13-C
# analogue), colored and tricolor (p9, the AC13 analogue); and it runs the
# SfM baseline with fewer pairs, to finish within 15 minutes on 2 cores. Its files are the
# full grid's, so `make ablation` afterwards adds only the missing cells; the
# report is its own (synth_demo_*).
GRID ?= full
ifeq ($(GRID),demo)
REPORT_NAME := synth_demo
POISSON_DEPTHS := 9 10
MESHES := gt $(addprefix p,$(POISSON_DEPTHS)) $(COMPACT_BASE)c $(TEXTURED_BASE)t
TABLE3_MESHES := p9c p9 p10 gt
STYLES_gt := textured
STYLES_p9 := colored tricolor
STYLES_p9c :=
STYLES_p9ct := textured
STYLES_p10 :=

TABLE2_STRATEGIES := I I_PA I_C_PA M_C_PA T_C_PA
SFM_OPTIONS := --pairs_per_image 8
else ifneq ($(GRID),full)
$(error GRID=$(GRID): synth.mk has the grids "full" (make ablation) and "demo")
endif
