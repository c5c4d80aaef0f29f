#include "libmesh/depth_map_io.h"
