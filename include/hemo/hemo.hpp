#pragma once
/// Umbrella header: the whole public API of Hemo.
#include "hemo/grid.hpp"
#include "hemo/io.hpp"
#include "hemo/kernels.hpp"
#include "hemo/neighbors.hpp"
#include "hemo/particles.hpp"
#include "hemo/sph.hpp"
#include "hemo/status.hpp"
#include "hemo/types.hpp"
#include "hemo/simulation.hpp"
#include "hemo/collision.hpp"
#include "hemo/surface.hpp"
#include "hemo/geometry.hpp"
