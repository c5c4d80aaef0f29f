#include "libmesh/obj_io.h"
