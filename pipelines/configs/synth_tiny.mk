# The tiny synthetic dataset (ml-synth --preset tiny): the pipeline smoke
# test's grid, a few seconds a stage. Same structure as synth.mk, smaller.

DATA ?= data/synth_tiny
SYNTH_PRESET ?= tiny
SYNTH_SEED ?= 1
SYNTH_OPTIONS ?=

THRESHOLDS := aachen
CONDITION_FIELD := 2

POISSON_DEPTHS := 7 8
POISSON_OPTIONS := --trim 5 --point_weight 1 --samples_per_node 1.5 --color 32
COMPACT_BASE := p8
COMPACT_OPTIONS := --ratio 0.2 --preserve_boundary
# The textured compact mesh (the paper's textured AC13-C), from the photos.
TEXTURED_BASE := p8c
TEXTURE_OPTIONS := --max_texture_size 1024
MESHES := gt $(addprefix p,$(POISSON_DEPTHS)) $(COMPACT_BASE)c $(TEXTURED_BASE)t
MESH_FILE_gt := $(DATA)/gt/scene.ply
AO_OPTIONS := --rays 16

MAX_SIDE := 320
RENDER_OPTIONS := --spp 1
STYLES_DEFAULT := colored tricolor
STYLES_gt := textured tricolor ao
STYLES_p7 :=
STYLES_p8ct := textured

FEATURE := sift
FEATURE_OPTIONS := --max_keypoints 2048 --max_side $(MAX_SIDE) --root_sift
TOP_K := 5
PAIRS_SOURCE := gt
GT_PAIRS_K := 10
RETRIEVE_OPTIONS := --clusters 16
MATCH_OPTIONS := --ratio 0.8

LOCALIZE_OPTIONS := --top_k $(TOP_K) --max_error_px 8 --pa_half_extent 1 --pa_step 0.25 --seed 0

TABLE2_MESH := gt
TABLE2_STRATEGIES := I I_C_PA M_PA T_PA
# No SfM row: twelve 320 x 240 photos overlap too little for COLMAP to
# triangulate (ml-sfm says so); the default dataset has it.
SFM_OPTIONS := --pairs_per_image 5
TABLE2_SFM_STRATEGY :=
# Table 3: real photos lifted with the depth of each mesh, coarsest first.
TABLE3_MESHES := p8c p7 p8 gt
TABLE3_STRATEGY := I_PA
TABLE4_STRATEGY := I_PA
