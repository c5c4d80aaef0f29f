#include "libmesh/image_io.h"
