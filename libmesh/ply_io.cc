#include "libmesh/ply_io.h"
