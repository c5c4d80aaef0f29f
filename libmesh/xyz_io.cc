#include "libmesh/xyz_io.h"
