#pragma once
// A plane cut through a closed organ surface, and the triangulation of the opening's cap.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <vector>

#include "hemo/surface.hpp"

namespace hemo::apps {

/// A triangulation of a plane region (triangulate_region).
struct RegionTriangulation {
  /// Points added inside the region; their ids follow the loops' vertices.
  std::vector<Eigen::Vector2d> interior;
  /// Counterclockwise triangles. Ids: the loops' vertices numbered in order over the loops (loop
  /// 0's first vertex is 0), then `interior`.
  std::vector<std::array<std::uint32_t, 3>> triangles;
  /// Steps that did not follow from the region's shape: ears clipped though they were not ears,
  /// holes found in no outer loop. 0 for a region whose loops are simple and do not cross.
  int forced = 0;
};

/// The constrained Delaunay triangulation of the region bounded by `loops` (closed polygons that
/// do not cross: outer boundaries counterclockwise, holes clockwise; two loops may share a point),
/// with points added inside it on a hexagonal lattice `spacing` apart (none where spacing <= 0)
/// and at least half a spacing from its boundary. Every loop edge is an edge of exactly one
/// triangle, in its direction, so that the region's boundary is the loops, whatever their shape
/// (a cut through a lobed organ gives C-shaped and nested openings, whose rings or fans from a
/// centre fold over themselves). Each hole is joined to the smallest outer loop around it by a
/// bridge, the polygon ear-clipped, its edges flipped until Delaunay, and each lattice point
/// inserted and its triangles flipped again.
RegionTriangulation triangulate_region(const std::vector<std::vector<Eigen::Vector2d>>& loops, double spacing);

/// Splits a closed mesh by the plane through `point` with `normal`: triangles that cross the
/// plane are split along it (a vertex within 1e-6 of the mesh's size from the plane counts as on
/// it, so no split leaves a sliver thinner than that), the vertices the two sides share are
/// duplicated, and the opening is capped on both sides by one triangulation of its loops in the
/// plane (triangulate_region, lattice 1.5 mean edges apart), so that each piece is closed again,
/// its cap lies in the plane without folds, and the pieces' volumes add up to the mesh's. The
/// pieces' triangles come first, in the order of the mesh's triangles they were cut from, then the
/// caps (from triangle *caps_from on, where given). A cut through an open mesh, whose opening runs
/// from rim to rim, is left uncapped. `side` gets +1 (the side the normal points to) or -1 per
/// vertex of the result.
SurfaceMesh cut_mesh(const SurfaceMesh& mesh, const Vec3f& point, const Vec3f& normal, std::vector<float>& side,
                     std::size_t* caps_from = nullptr);

}  // namespace hemo::apps
