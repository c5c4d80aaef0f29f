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
MESHES := gt $(addprefix p,$(POISSON_DEPTHS)) $(COMPACT_BASE)c
MESH_FILE_gt := $(DATA)/gt/scene.ply
AO_OPTIONS := --rays 32

# ---- renders ----
MAX_SIDE := 800
RENDER_OPTIONS := --spp 4
# Styles per mesh; textured needs wedge UVs (the ground truth).
STYLES_DEFAULT := colored ao tricolor
STYLES_gt := textured colored ao tricolor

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
# Table 4 (photos vs renderings of every mesh) with this strategy.
TABLE4_STRATEGY := I_PA
