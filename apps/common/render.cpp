#include "render.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <omp.h>

#include "hemo/parallel.hpp"

#include "font.hpp"
#include "plot.hpp"

namespace hemo::apps {

Camera camera_for_box(const Aabb& box, const Vec3f& up_in, int width, int height, float fov_degrees) {
  Camera cam;
  cam.width = width, cam.height = height;
  cam.fov_degrees = fov_degrees;
  const Vec3f up = up_in.norm() > 0.0f ? Vec3f(up_in.normalized()) : Vec3f(0, 0, 1);
  // Two horizontal directions: "right" and "back" (the viewer stands in front, at -back).
  const Vec3f seed = std::fabs(up.x()) < 0.9f ? Vec3f(1, 0, 0) : Vec3f(0, 1, 0);
  const Vec3f right = (seed - seed.dot(up) * up).normalized();
  const Vec3f back = up.cross(right);
  const Vec3f dir = (-0.5f * right - 1.0f * back + 0.75f * up).normalized();
  const Vec3f c = 0.5f * (box.lo + box.hi);
  const float radius = std::max(0.5f * (box.hi - box.lo).norm(), 1e-6f);
  const float half = 0.5f * cam.fov_degrees * 3.14159265f / 180.0f;
  cam.target = c;
  cam.eye = c + dir * (1.05f * radius / std::sin(half));
  cam.up = up;
  return cam;
}

Image render(std::span<const RenderMesh> meshes, const Camera& cam) {
  Image img;
  img.width = cam.width, img.height = cam.height;
  const int W = cam.width, H = cam.height;
  std::vector<float> color(3 * static_cast<std::size_t>(W) * H);
  std::vector<float> inv_depth(static_cast<std::size_t>(W) * H, 0.0f);  // 1 / z, 0 = nothing
  // Background: a soft vertical gradient.
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const float t = static_cast<float>(y) / std::max(1, H - 1);
      float* c = &color[3 * (static_cast<std::size_t>(y) * W + x)];
      c[0] = 0.80f - 0.25f * t, c[1] = 0.83f - 0.25f * t, c[2] = 0.88f - 0.22f * t;
    }
  const Vec3f f = (cam.target - cam.eye).normalized();
  const Vec3f rt = f.cross(cam.up).normalized();
  const Vec3f u = rt.cross(f);
  const float focal = 0.5f * H / std::tan(0.5f * cam.fov_degrees * 3.14159265f / 180.0f);
  // Key light from above, left and behind the viewer; the fill is a headlight.
  const Vec3f key = (0.8f * u - 0.45f * rt - 0.6f * f).normalized();
  const int threads = threads_for(cam.threads, static_cast<std::size_t>(H) * 64);

  std::vector<Vec3f> normal, view;  // per vertex: world normal, camera coordinates (x, y, z)
  for (const RenderMesh& mesh : meshes) {
    const std::size_t nv = mesh.vertices.size();
    normal.assign(nv, Vec3f::Zero());
    view.resize(nv);
    for (const Triangle& t : mesh.triangles) {
      if (t[0] >= nv || t[1] >= nv || t[2] >= nv) continue;
      const Vec3f n = (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
      if (!n.allFinite()) continue;
      for (int k = 0; k < 3; ++k) normal[t[k]] += n;  // area-weighted
    }
    for (std::size_t v = 0; v < nv; ++v) {
      const Vec3f d = mesh.vertices[v] - cam.eye;
      view[v] = Vec3f(d.dot(rt), d.dot(u), d.dot(f));
      const float len = normal[v].norm();
      normal[v] = len > 0.0f ? Vec3f(normal[v] / len) : Vec3f::Zero();
    }
    const Vec3f base(mesh.color[0], mesh.color[1], mesh.color[2]);
    // Each thread draws every triangle into its own band of rows: no pixel is shared, and each
    // pixel sees the triangles in the same order whatever the thread count.
#pragma omp parallel num_threads(threads)
    {
      const int bands = omp_get_num_threads(), band = omp_get_thread_num();
      const int band_lo = H * band / bands, band_hi = H * (band + 1) / bands - 1;
      for (const Triangle& t : mesh.triangles) {
        if (t[0] >= nv || t[1] >= nv || t[2] >= nv) continue;
        const Vec3f* p[3] = {&view[t[0]], &view[t[1]], &view[t[2]]};
        if (p[0]->z() <= 1e-6f || p[1]->z() <= 1e-6f || p[2]->z() <= 1e-6f) continue;  // behind the eye
        float sx[3], sy[3], iz[3];
        for (int k = 0; k < 3; ++k) {
          iz[k] = 1.0f / p[k]->z();
          sx[k] = 0.5f * W + p[k]->x() * iz[k] * focal;
          sy[k] = 0.5f * H - p[k]->y() * iz[k] * focal;
        }
        const float area = (sx[1] - sx[0]) * (sy[2] - sy[0]) - (sx[2] - sx[0]) * (sy[1] - sy[0]);
        if (!(std::fabs(area) > 1e-12f)) continue;
        // The triangle's pixel box within [lo, hi], bounded before the conversion: a vertex just
        // in front of the eye projects to screen coordinates beyond an int.
        auto pixel = [](float v, int lo, int hi) {
          if (!(v > static_cast<float>(lo))) return lo;  // also NaN
          return v < static_cast<float>(hi) ? static_cast<int>(v) : hi;
        };
        const int x0 = pixel(std::floor(std::min({sx[0], sx[1], sx[2]})), 0, W);
        const int x1 = pixel(std::ceil(std::max({sx[0], sx[1], sx[2]})), -1, W - 1);
        const int y0 = pixel(std::floor(std::min({sy[0], sy[1], sy[2]})), band_lo, band_hi + 1);
        const int y1 = pixel(std::ceil(std::max({sy[0], sy[1], sy[2]})), band_lo - 1, band_hi);
        if (y0 > y1) continue;
        const Vec3f* n[3] = {&normal[t[0]], &normal[t[1]], &normal[t[2]]};
        const Vec3f* w[3] = {&mesh.vertices[t[0]], &mesh.vertices[t[1]], &mesh.vertices[t[2]]};
        const Vec3f flat = (*w[1] - *w[0]).cross(*w[2] - *w[0]).normalized();
        if (mesh.cutaway) {
          const Vec3f centroid = (*w[0] + *w[1] + *w[2]) / 3.0f;
          const Vec3f outer = flat.dot(centroid - mesh.cutaway_center) >= 0.0f ? flat : Vec3f(-flat);
          if (outer.dot(cam.eye - centroid) > 0.0f) continue;
        }
        for (int y = y0; y <= y1; ++y)
          for (int x = x0; x <= x1; ++x) {
            const float px = x + 0.5f, py = y + 0.5f;
            // Barycentric weights in screen space (edge functions), inside test with either winding.
            float b[3];
            b[0] = ((sx[1] - px) * (sy[2] - py) - (sx[2] - px) * (sy[1] - py)) / area;
            b[1] = ((sx[2] - px) * (sy[0] - py) - (sx[0] - px) * (sy[2] - py)) / area;
            b[2] = 1.0f - b[0] - b[1];
            if (b[0] < 0.0f || b[1] < 0.0f || b[2] < 0.0f) continue;
            const float z_inv = b[0] * iz[0] + b[1] * iz[1] + b[2] * iz[2];
            const std::size_t pix = static_cast<std::size_t>(y) * W + x;
            if (z_inv <= inv_depth[pix]) continue;  // something nearer is already there
            inv_depth[pix] = z_inv;
            // Perspective-correct weights for the normal and the position.
            float q[3];
            for (int k = 0; k < 3; ++k) q[k] = b[k] * iz[k] / z_inv;
            Vec3f nn = q[0] * *n[0] + q[1] * *n[1] + q[2] * *n[2];
            nn = nn.norm() > 1e-12f ? Vec3f(nn.normalized()) : flat;
            const Vec3f pos = q[0] * *w[0] + q[1] * *w[1] + q[2] * *w[2];
            const Vec3f to_eye = (cam.eye - pos).normalized();
            if (nn.dot(to_eye) < 0.0f) nn = -nn;  // both sides lit (open meshes, the inside of a tray)
            const float diffuse = std::max(0.0f, nn.dot(key)), fill = std::max(0.0f, nn.dot(to_eye));
            const Vec3f half = (key + to_eye).normalized();
            const float c1 = std::max(0.0f, nn.dot(half)), c3 = c1 * c1 * c1, c6 = c3 * c3, c12 = c6 * c6, c24 = c12 * c12;
            const float spec = mesh.specular * c24 * c24;  // Blinn-Phong, exponent 48
            float* c = &color[3 * pix];
            for (int k = 0; k < 3; ++k) c[k] = base[k] * (0.14f + 0.62f * diffuse + 0.30f * fill) + spec;
          }
      }
    }  // omp parallel
  }
  // To sRGB, roughly (gamma 2.2), through a table of 4096 steps.
  std::array<unsigned char, 4097> to_srgb;
  for (int i = 0; i <= 4096; ++i) to_srgb[i] = static_cast<unsigned char>(std::lround(255.0f * std::pow(i / 4096.0f, 1.0f / 2.2f)));
  img.rgb.resize(color.size());
  for (std::size_t i = 0; i < color.size(); ++i)
    img.rgb[i] = to_srgb[static_cast<int>(std::lround(4096.0f * std::clamp(color[i], 0.0f, 1.0f)))];
  return img;
}

Status write_picture(const Camera& camera, std::span<const Vec3f> vertices, std::span<const Triangle> triangles,
                     std::span<const PicturePart> parts, const SurfaceMesh& blood, const std::filesystem::path& file,
                     const Aabb* ground, std::string_view caption) {
  std::vector<RenderMesh> meshes;
  SurfaceMesh floor;
  if (ground && !ground->empty()) {
    int a = 0;
    for (int k = 1; k < 3; ++k)
      if (std::fabs(camera.up[k]) > std::fabs(camera.up[a])) a = k;
    const int b = (a + 1) % 3, c = (a + 2) % 3;
    // Just below the face, so blood resting on it is drawn over it.
    const float level = camera.up[a] > 0.0f ? ground->lo[a] - 1e-4f * (ground->hi[a] - ground->lo[a])
                                             : ground->hi[a] + 1e-4f * (ground->hi[a] - ground->lo[a]);
    for (int k = 0; k < 4; ++k) {
      Vec3f v;
      v[a] = level;
      v[b] = (k == 1 || k == 2) ? ground->hi[b] : ground->lo[b];
      v[c] = k >= 2 ? ground->hi[c] : ground->lo[c];
      floor.vertices.push_back(v);
    }
    floor.triangles = {{0, 1, 2}, {0, 2, 3}};
    meshes.push_back(RenderMesh{floor.vertices, floor.triangles, {0.78f, 0.78f, 0.80f}, 0.0f});
  }
  for (const PicturePart& p : parts) {
    if (p.first_triangle + p.triangle_count > triangles.size())
      return Status::error("picture: a tissue part's triangles lie beyond the surface's");
    RenderMesh m;
    m.vertices = vertices;
    m.triangles = triangles.subspan(p.first_triangle, p.triangle_count);
    m.color = p.closed ? std::array<float, 3>{0.72f, 0.36f, 0.33f} : std::array<float, 3>{0.62f, 0.63f, 0.66f};
    m.specular = p.closed ? 0.15f : 0.0f;
    m.cutaway = !p.closed;
    m.cutaway_center = p.center;
    meshes.push_back(m);
  }
  meshes.push_back(RenderMesh{blood.vertices, blood.triangles, {0.45f, 0.01f, 0.02f}, 0.55f});
  Image img = render(meshes, camera);
  // Twice the font's size from 960 pixels wide up (a line of ~75 characters), once below.
  const int scale = img.width >= 960 ? 2 : 1;
  draw_text(img.rgb.data(), img.width, img.height, 8 * scale, 8 * scale, caption, {50, 50, 55}, scale);
  return write_png(file, img.width, img.height, img.rgb);
}

}  // namespace hemo::apps
