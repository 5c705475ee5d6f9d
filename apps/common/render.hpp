#pragma once
/// A small software renderer for pictures of a run: triangle meshes (tissue, the blood's
/// reconstructed surface) rasterised with a depth buffer, smooth normals and a key light plus a
/// soft fill, written as PNG. No GPU or window needed, so CI and headless machines make the same
/// images.
#include <array>
#include <filesystem>
#include <span>
#include <string_view>
#include <vector>

#include "hemo/fluid_surface.hpp"
#include "hemo/sph.hpp"
#include "hemo/status.hpp"
#include "hemo/surface.hpp"

namespace hemo::apps {

/// Radius of the blood's surface around each particle in pictures and surface frames, in
/// particle radii: at 1 a film one particle thick (centres 2 r apart) shows as touching spheres,
/// full of holes; at 1.3 it is a sheet.
inline constexpr float kSurfaceRadius = 1.3f;

/// The blood surface's settings for pictures and surface frames of a fluid: kSurfaceRadius
/// particle radii around each particle, the fluid's support.
inline FluidSurfaceSettings picture_surface_settings(const FluidSettings& fluid, int threads) {
  FluidSurfaceSettings s;
  s.particle_radius = kSurfaceRadius * fluid.particle_radius;
  s.support = fluid.support();
  s.threads = threads;
  return s;
}

struct Camera {
  Vec3f eye{0, -1, 0.5f}, target{0, 0, 0}, up{0, 0, 1};
  float fov_degrees = 35.0f;  ///< vertical field of view
  int width = 960, height = 720;
  int threads = 0;            ///< OpenMP threads drawing (0 = default); the image does not depend on it
};

/// A camera that frames the box [lo, hi], looking from the front left and above (up = `up`).
Camera camera_for_box(const Aabb& box, const Vec3f& up = Vec3f(0, 0, 1), int width = 960, int height = 720,
                      float fov_degrees = 35.0f);

struct RenderMesh {
  std::span<const Vec3f> vertices;
  std::span<const Triangle> triangles;
  std::array<float, 3> color{0.8f, 0.8f, 0.8f};  ///< linear RGB, 0..1
  float specular = 0.0f;                         ///< highlight strength (wet blood ~0.6)
  /// Cut-away of a container (a tray, a box of walls): triangles whose outer side, the side away
  /// from this point, faces the eye are not drawn, so the near walls do not hide what is inside.
  bool cutaway = false;
  Vec3f cutaway_center{0, 0, 0};
};

struct Image {
  int width = 0, height = 0;
  std::vector<unsigned char> rgb;  ///< rows top to bottom
  const unsigned char* at(int x, int y) const { return &rgb[3 * (static_cast<std::size_t>(y) * width + x)]; }
};

/// Renders the meshes (both sides of every triangle lit; nearer surfaces hide farther ones) on a
/// light background.
Image render(std::span<const RenderMesh> meshes, const Camera& camera);

/// A run's tissue part: a range of the tissue surface's triangles.
struct PicturePart {
  std::size_t first_triangle = 0, triangle_count = 0;
  bool closed = true;         ///< an organ (pink); else a container (grey, near walls cut away)
  Vec3f center{0, 0, 0};      ///< of an open part: the cut-away's centre
};

/// One frame's picture as PNG: the tissue's parts and the blood's surface, wet red; with
/// `ground`, that box's face lowest along the camera's up (the fluid domain's floor) in light grey;
/// `caption` (e.g. the frame's time) written in its top left corner.
Status write_picture(const Camera& camera, std::span<const Vec3f> tissue_vertices,
                     std::span<const Triangle> tissue_triangles, std::span<const PicturePart> parts,
                     const SurfaceMesh& blood, const std::filesystem::path& file, const Aabb* ground = nullptr,
                     std::string_view caption = {});

}  // namespace hemo::apps
