#include "libmesh/camera.h"
