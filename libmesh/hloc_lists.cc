#include "libmesh/hloc_lists.h"
