#include <gtest/gtest.h>

#include <vector>

#include "../meshes.hpp"
#include "../png.hpp"
#include "../scratch.hpp"
#include "render.hpp"
#include "validation.hpp"

using namespace hemo;
using apps::Camera;
using apps::Image;
using apps::RenderMesh;

namespace {

RenderMesh mesh_of(const SurfaceMesh& m, std::array<float, 3> color) { return RenderMesh{m.vertices, m.triangles, color, 0.0f}; }

bool reddish(const unsigned char* c) { return c[0] > 2 * c[1] && c[0] > 2 * c[2]; }
bool bluish(const unsigned char* c) { return c[2] > 2 * c[0] && c[2] > 2 * c[1]; }

}  // namespace

TEST(Render, NearerSurfacesHideFartherOnesWhateverTheDrawingOrder) {
  Camera cam;
  cam.eye = Vec3f(0, -1, 0);
  cam.target = Vec3f(0, 0, 0);
  cam.width = 160, cam.height = 120;
  const SurfaceMesh near_red = hemo::test::closed_box(Vec3f(-0.1f, -0.1f, -0.1f), Vec3f(0.1f, 0.0f, 0.1f));
  const SurfaceMesh far_blue = hemo::test::closed_box(Vec3f(0.0f, 0.2f, -0.3f), Vec3f(0.5f, 0.3f, 0.3f));
  for (int order = 0; order < 2; ++order) {
    std::vector<RenderMesh> meshes = {mesh_of(near_red, {1, 0, 0}), mesh_of(far_blue, {0, 0, 1})};
    if (order) std::swap(meshes[0], meshes[1]);
    const Image img = apps::render(meshes, cam);
    ASSERT_EQ(img.rgb.size(), 3u * 160 * 120);
    EXPECT_TRUE(reddish(img.at(82, 60))) << "order " << order;  // both cover it: the red one is nearer
    EXPECT_TRUE(bluish(img.at(130, 60))) << "order " << order;  // only the blue one
    const unsigned char* bg = img.at(2, 2);
    EXPECT_FALSE(reddish(bg) || bluish(bg));
  }
}

TEST(Render, TheBoxCameraFramesTheBoxAndTheCutawayShowsWhatIsInside) {
  const Vec3f lo(0.1f, -0.2f, 0.0f), hi(0.4f, 0.1f, 0.25f);
  const Camera cam = apps::camera_for_box(Aabb{lo, hi}, Vec3f(0, 0, 1), 200, 150);
  const SurfaceMesh tray = apps::open_box(lo, hi);
  const Vec3f c = 0.5f * (lo + hi);
  const SurfaceMesh organ = hemo::test::closed_box(c - Vec3f(0.03f, 0.03f, 0.03f), c + Vec3f(0.03f, 0.03f, 0.03f));
  RenderMesh walls = mesh_of(tray, {0.6f, 0.6f, 0.6f});
  const RenderMesh red = mesh_of(organ, {1, 0, 0});
  // Without the cut-away the near walls hide the organ; the whole box lies inside the picture.
  Image img = apps::render(std::vector<RenderMesh>{walls, red}, cam);
  EXPECT_FALSE(reddish(img.at(100, 75)));
  const Image background = apps::render(std::vector<RenderMesh>{}, cam);
  for (int x = 0; x < 200; ++x)
    for (int y : {0, 149}) EXPECT_TRUE(std::equal(img.at(x, y), img.at(x, y) + 3, background.at(x, y))) << x << "," << y;
  EXPECT_FALSE(std::equal(img.at(100, 75), img.at(100, 75) + 3, background.at(100, 75)));
  walls.cutaway = true;
  walls.cutaway_center = c;
  img = apps::render(std::vector<RenderMesh>{walls, red}, cam);
  EXPECT_TRUE(reddish(img.at(100, 75)));
  // Drawn in bands of rows by threads: the same picture on one, two or three.
  for (int threads : {1, 2, 3}) {
    Camera c2 = cam;
    c2.threads = threads;
    EXPECT_EQ(apps::render(std::vector<RenderMesh>{walls, red}, c2).rgb, img.rgb) << threads << " threads";
  }
}

TEST(Render, APictureCarriesItsCaptionInItsTopLeftCornerAndNothingElseChanges) {
  const Vec3f lo(0.0f, 0.0f, 0.0f), hi(0.2f, 0.2f, 0.1f);
  const Camera cam = apps::camera_for_box(Aabb{lo, hi}, Vec3f(0, 0, 1), 320, 240);
  const SurfaceMesh organ = hemo::test::closed_box(Vec3f(0.05f, 0.05f, 0.0f), Vec3f(0.15f, 0.15f, 0.08f));
  const apps::PicturePart part{0, organ.triangles.size(), true, Vec3f::Zero()};
  const SurfaceMesh no_blood;
  const auto dir = hemo::test::scratch_dir("render");
  ASSERT_TRUE(apps::write_picture(cam, organ.vertices, organ.triangles, std::span(&part, 1), no_blood, dir / "plain.png").ok());
  ASSERT_TRUE(apps::write_picture(cam, organ.vertices, organ.triangles, std::span(&part, 1), no_blood,
                                  dir / "captioned.png", nullptr, "t = 1.25 s   4704 blood particles")
                  .ok());
  const std::vector<unsigned char> plain = hemo::test::read_png(dir / "plain.png", 320, 240);
  const std::vector<unsigned char> captioned = hemo::test::read_png(dir / "captioned.png", 320, 240);
  ASSERT_EQ(plain.size(), captioned.size());
  ASSERT_FALSE(plain.empty());
  // Below 960 pixels wide the caption is the font at scale 1 from (8, 8): 34 characters of 6
  // pixels, 7 rows. Inside that box its ink, dark grey; outside it every pixel as without it.
  std::size_t ink = 0, changed_outside = 0;
  for (int y = 0; y < 240; ++y)
    for (int x = 0; x < 320; ++x) {
      const std::size_t q = 3 * (static_cast<std::size_t>(y) * 320 + x);
      const bool differs = !std::equal(&plain[q], &plain[q] + 3, &captioned[q]);
      const bool inside = x >= 8 && x < 8 + 34 * 6 && y >= 8 && y < 8 + 7;
      if (inside) ink += captioned[q] == 50 && captioned[q + 1] == 50 && captioned[q + 2] == 55;
      else changed_outside += differs;
    }
  EXPECT_GT(ink, 34u * 8u);
  EXPECT_EQ(changed_outside, 0u);
}
