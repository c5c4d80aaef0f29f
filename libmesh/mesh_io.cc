#include "libmesh/mesh_io.h"
