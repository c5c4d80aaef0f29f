#include "libmesh/draco_io.h"
