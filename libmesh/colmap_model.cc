#include "libmesh/colmap_model.h"
