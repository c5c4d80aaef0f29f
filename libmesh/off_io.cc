#include "libmesh/off_io.h"
