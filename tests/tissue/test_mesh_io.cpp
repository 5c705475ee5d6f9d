#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <cstring>
#include <iomanip>
#include <map>
#include <sstream>

#include "hemo/surface.hpp"
#include "../meshes.hpp"
#include "../mutate.hpp"
#include "../scratch.hpp"

using namespace hemo;
using hemo::test::volume;
namespace fs = std::filesystem;

namespace {

fs::path data(const std::string& name) { return fs::path(HEMO_DATA_DIR) / "meshes" / name; }

fs::path temp(const std::string& name) { return test::scratch_dir("mesh") / name; }

void write(const fs::path& p, const std::string& s) { std::ofstream(p, std::ios::binary) << s; }

/// Closed 2-manifold: every undirected edge used by exactly two triangles, in opposite directions.
bool closed_manifold(const SurfaceMesh& m) {
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> directed;
  for (const Triangle& t : m.triangles)
    for (int k = 0; k < 3; ++k) ++directed[{t[k], t[(k + 1) % 3]}];
  for (const auto& [e, n] : directed)
    if (n != 1 || !directed.count({e.second, e.first})) return false;
  return true;
}


}  // namespace

TEST(MeshIo, RealOrganMeshesLoadClosedAndOutwardWound) {
  struct Expect {
    const char* file;
    std::size_t triangles, vertices;
  };
  for (const Expect& e : {Expect{"liver_openhelp.stl", 30726, 15365}, Expect{"liver_openhelp_2052.stl", 2052, 1028},
                          Expect{"liver_openhelp_4410.stl", 4410, 2207}, Expect{"liver_openhelp_13070.stl", 13070, 6537},
                          Expect{"kidney_left_openhelp.stl", 6570, 3287}, Expect{"gallbladder_lapgym.stl", 14700, 7352},
                          Expect{"liver_sofa_smooth.obj", 4384, 2194}}) {
    SurfaceMesh m;
    const Status s = load_mesh(data(e.file), m, {0.001f, true});
    ASSERT_TRUE(s.ok()) << s.message();
    EXPECT_EQ(m.triangles.size(), e.triangles) << e.file;
    EXPECT_EQ(m.vertices.size(), e.vertices) << e.file;
    EXPECT_TRUE(closed_manifold(m)) << e.file;
    EXPECT_GT(volume(m), 0.0) << e.file << " should be wound counter-clockwise seen from outside";
    TissueSurface t;
    ASSERT_TRUE(t.set_mesh(m).ok());
    EXPECT_EQ(t.degenerate_count(), 0u) << e.file;
  }
  SurfaceMesh liver;
  ASSERT_TRUE(load_mesh(data("liver_openhelp_13070.stl"), liver, {0.001f, true}).ok());
  EXPECT_NEAR(volume(liver), 1.82e6 * 1e-9, 0.02e6 * 1e-9);  // SOURCES.md: about 1.82e6 mm^3
}

TEST(MeshIo, StlAsciiAndPlyRoundTrips) {
  SurfaceMesh ref;
  ASSERT_TRUE(load_mesh(data("liver_openhelp_2052.stl"), ref).ok());
  // ASCII STL.
  {
    std::ofstream f(temp("a.stl"));
    f << "solid test\n";
    for (const Triangle& t : ref.triangles) {
      f << " facet normal 0 0 0\n  outer loop\n";
      for (std::uint32_t i : t) f << "   vertex " << std::setprecision(9) << ref.vertices[i].x() << ' ' << ref.vertices[i].y() << ' ' << ref.vertices[i].z() << "\n";
      f << "  endloop\n endfacet\n";
    }
    f << "endsolid test\n";
  }
  SurfaceMesh a;
  ASSERT_TRUE(load_mesh(temp("a.stl"), a).ok());
  EXPECT_EQ(a.triangles.size(), ref.triangles.size());
  EXPECT_EQ(a.vertices.size(), ref.vertices.size());
  // ASCII PLY and binary little-endian PLY.
  {
    std::ofstream f(temp("a.ply"));
    f << "ply\nformat ascii 1.0\ncomment x\nelement vertex " << ref.vertices.size()
      << "\nproperty float x\nproperty float y\nproperty float z\nelement face " << ref.triangles.size()
      << "\nproperty list uchar int vertex_indices\nend_header\n" << std::setprecision(9);
    for (const Vec3f& v : ref.vertices) f << v.x() << ' ' << v.y() << ' ' << v.z() << "\n";
    for (const Triangle& t : ref.triangles) f << "3 " << t[0] << ' ' << t[1] << ' ' << t[2] << "\n";
  }
  {
    std::ofstream f(temp("b.ply"), std::ios::binary);
    f << "ply\nformat binary_little_endian 1.0\nelement vertex " << ref.vertices.size()
      << "\nproperty double x\nproperty double y\nproperty double z\nproperty uchar red\nelement face "
      << ref.triangles.size() << "\nproperty list uchar uint vertex_indices\nend_header\n";
    for (const Vec3f& v : ref.vertices) {
      for (int k = 0; k < 3; ++k) { const double d = v[k]; f.write(reinterpret_cast<const char*>(&d), 8); }
      f.put(7);
    }
    for (const Triangle& t : ref.triangles) {
      f.put(3);
      f.write(reinterpret_cast<const char*>(t.data()), 12);
    }
  }
  for (const char* name : {"a.ply", "b.ply"}) {
    SurfaceMesh p;
    const Status s = load_mesh(temp(name), p);
    ASSERT_TRUE(s.ok()) << s.message();
    EXPECT_EQ(p.triangles, ref.triangles) << name;
    ASSERT_EQ(p.vertices.size(), ref.vertices.size());
    for (std::size_t i = 0; i < p.vertices.size(); ++i) EXPECT_EQ(p.vertices[i], ref.vertices[i]) << name;
  }
  // Binary STL writer round trip.
  ASSERT_TRUE(save_stl(temp("c.stl"), ref).ok());
  SurfaceMesh c;
  ASSERT_TRUE(load_mesh(temp("c.stl"), c).ok());
  EXPECT_EQ(c.triangles, ref.triangles);
}

TEST(MeshIo, ObjVertexLinesWithWeightsColoursNormalsAndQuadsLoad) {
  // What the vertex-line check must let through: w, vertex colours, vn / vt lines, comments,
  // indentation, CRLF line ends, a quad (triangulated).
  write(temp("forms.obj"),
        "# comment\r\nv 0 0 0 1\r\n\tv 1 0 0 0.5 0.5 0.5\r\nv 1 1 0\r\nv 0 1 0\r\nvn 0 0 1\r\nvt 0 0\r\n"
        "f 1//1 2//1 3//1 4//1\r\n");
  SurfaceMesh m;
  const Status s = load_mesh(temp("forms.obj"), m);
  ASSERT_TRUE(s.ok()) << s.message();
  ASSERT_EQ(m.vertices.size(), 4u);
  EXPECT_EQ(m.vertices[1], Vec3f(1, 0, 0));
  EXPECT_EQ(m.vertices[2], Vec3f(1, 1, 0));
  EXPECT_EQ(m.triangles.size(), 2u);
}

TEST(MeshIo, MalformedFilesGiveClearErrors) {
  struct Case {
    const char* name;
    std::string content;
    const char* expect;  // part of the message
  };
  std::string truncated(84 + 50 * 2, '\0');
  truncated[80] = 5;  // claims 5 triangles, holds 2
  std::string nan_stl(84 + 50, '\0');
  nan_stl[80] = 1;
  const float nanv = std::nanf("");
  std::memcpy(&nan_stl[84 + 12], &nanv, 4);
  const Case cases[] = {
      {"empty.stl", "", "empty"},
      {"trunc.stl", truncated, "does not match"},
      {"nan.stl", nan_stl, "NaN"},
      {"garbage.stl", std::string(200, 'x'), "nor an ASCII STL"},
      {"bad_ascii.stl", "solid a\nfacet normal 0 0 0\nouter loop\nvertex 1 2 oops\n", "unreadable"},
      {"index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "vertex"},
      {"noface.obj", "v 0 0 0\n", "no faces"},
      // tinyobjloader alone read these as points at 0.
      {"word.obj", "v 1 1 0\nv abc 0 0\nv 0 1 0\nf 1 2 3\n", "line 2: vertex coordinate 'abc'"},
      {"two.obj", "v 1 1 0\n  v 1 0\nv 0 1 0\nf 1 2 3\n", "line 2: a vertex needs 3 coordinates"},
      {"nan.obj", "v 1 1 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "not a finite number"},
      {"inf.obj", "v 1 1 0\nv 1e39 0 0\nv 0 1 0\nf 1 2 3\n", "absurdly large"},
      {"empty.obj", "", "empty"},
      {"range.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                    "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n",
       "refers to vertex 7"},
      {"short.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                    "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0\n",
       "ends early"},
      {"word.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                   "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\nabc 0 0\n0 1 0\n3 0 1 2\n",
       "element 'vertex' 1: 'abc' is not a number"},
      {"huge.ply", "ply\nformat ascii 1.0\nelement vertex 99999999999\nproperty float x\nend_header\n", "absurdly large"},
      {"big_endian.ply", "ply\nformat binary_big_endian 1.0\nend_header\n", "not supported"},
      {"mesh.xyz", "1 2 3\n", "unknown mesh format"},
  };
  for (const Case& c : cases) {
    write(temp(c.name), c.content);
    SurfaceMesh m;
    const Status s = load_mesh(temp(c.name), m);
    EXPECT_FALSE(s.ok()) << c.name;
    EXPECT_NE(s.message().find(c.expect), std::string::npos) << c.name << ": " << s.message();
    EXPECT_NE(s.message().find(c.name), std::string::npos) << "message should name the file: " << s.message();
    EXPECT_TRUE(m.vertices.empty() && m.triangles.empty());
  }
  SurfaceMesh m;
  EXPECT_NE(load_mesh(temp("does_not_exist.stl"), m).message().find("no such file"), std::string::npos);
}

TEST(TissueSurface, PositionUpdatesAndTopologyChanges) {
  SurfaceMesh m;
  m.vertices = {Vec3f(0, 0, 0), Vec3f(1, 0, 0), Vec3f(0, 1, 0), Vec3f(1, 1, 0)};
  m.triangles = {{0, 1, 2}, {1, 3, 2}};
  TissueSurface s;
  ASSERT_TRUE(s.set_mesh(m).ok());
  std::vector<Vec3f> moved = m.vertices;
  for (Vec3f& v : moved) v.z() += 0.5f;
  ASSERT_TRUE(s.set_positions(moved).ok());
  EXPECT_EQ(s.previous_vertices()[0].z(), 0.0f);
  EXPECT_EQ(s.vertices()[0].z(), 0.5f);
  moved.pop_back();
  EXPECT_FALSE(s.set_positions(moved).ok());  // wrong count: a cut needs set_mesh
  moved.push_back(Vec3f(std::nanf(""), 0, 0));
  EXPECT_NE(s.set_positions(moved).message().find("NaN"), std::string::npos);
  moved.back() = Vec3f(0, 2e30f, 0);  // finite, but its squared distances overflow
  EXPECT_NE(s.set_positions(moved).message().find("absurdly large"), std::string::npos);
  EXPECT_EQ(s.vertices()[0].z(), 0.5f) << "a refused update leaves the surface as it was";
  // Cut: a new triangle list, with previous positions for the new vertex list.
  SurfaceMesh cut;
  cut.vertices = {Vec3f(0, 0, 1), Vec3f(1, 0, 1), Vec3f(0, 1, 1), Vec3f(0.5f, 0.5f, 1), Vec3f(0.5f, 0.5f, 1)};
  cut.triangles = {{0, 1, 3}, {0, 4, 2}, {3, 3, 1}};
  std::vector<Vec3f> prev = cut.vertices;
  for (Vec3f& v : prev) v.z() -= 0.1f;
  ASSERT_TRUE(s.set_mesh(cut, prev).ok());
  EXPECT_EQ(s.triangle_count(), 3u);
  EXPECT_EQ(s.degenerate_count(), 1u);
  EXPECT_EQ(s.previous_vertices()[4].z(), 0.9f);
  cut.triangles.push_back({0, 1, 5});
  EXPECT_NE(s.set_mesh(cut).message().find("refers to vertex 5"), std::string::npos);
}

// Each chunk of the spatial order lists exactly the distinct vertices of its triangles (the
// detector's chunk boxes are built from them), and the lists follow a new triangle list.
// Damaged files in every format the loader reads: each mutation of a valid octahedron (a changed
// byte, a lost or repeated span, a cut, a number turned extreme or into a word) either loads as a
// mesh that passes validate_mesh or fails with a message naming the file; never a crash, a throw
// or a mesh with NaN or stray indices. Both outcomes must occur, or the mutations test nothing.
TEST(MeshIo, DamagedFilesLoadAsValidMeshesOrFailWithAMessage) {
  const std::vector<Vec3f> V = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  const std::vector<Triangle> T = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  std::ostringstream obj, stl, ply;
  for (const Vec3f& v : V) obj << "v " << v.x() << ' ' << v.y() << ' ' << v.z() << "\n";
  obj << "vn 0 0 1\nvt 0 0\n";
  for (const Triangle& t : T) obj << "f " << t[0] + 1 << "/1/1 " << t[1] + 1 << "/1/1 " << t[2] + 1 << "/1/1\n";
  stl << "solid octa\n";
  for (const Triangle& t : T) {
    stl << " facet normal 0 0 1\n  outer loop\n";
    for (int k = 0; k < 3; ++k) stl << "   vertex " << V[t[k]].x() << ' ' << V[t[k]].y() << ' ' << V[t[k]].z() << "\n";
    stl << "  endloop\n endfacet\n";
  }
  stl << "endsolid octa\n";
  auto ply_header = [&](const char* format) {
    return std::string("ply\nformat ") + format + " 1.0\nelement vertex " + std::to_string(V.size()) +
           "\nproperty float x\nproperty float y\nproperty float z\nelement face " + std::to_string(T.size()) +
           "\nproperty list uchar int vertex_indices\nend_header\n";
  };
  ply << ply_header("ascii");
  for (const Vec3f& v : V) ply << v.x() << ' ' << v.y() << ' ' << v.z() << "\n";
  for (const Triangle& t : T) ply << "3 " << t[0] << ' ' << t[1] << ' ' << t[2] << "\n";
  std::string bin_ply = ply_header("binary_little_endian");
  auto put = [](std::string& s, const auto& value) { s.append(reinterpret_cast<const char*>(&value), sizeof value); };
  for (const Vec3f& v : V) put(bin_ply, v.x()), put(bin_ply, v.y()), put(bin_ply, v.z());
  for (const Triangle& t : T) {
    put(bin_ply, std::uint8_t{3});
    for (int k = 0; k < 3; ++k) put(bin_ply, static_cast<std::int32_t>(t[k]));
  }
  std::string bin_stl(80, '\0');
  put(bin_stl, static_cast<std::uint32_t>(T.size()));
  for (const Triangle& t : T) {
    for (float n : {0.0f, 0.0f, 1.0f}) put(bin_stl, n);
    for (int k = 0; k < 3; ++k) put(bin_stl, V[t[k]].x()), put(bin_stl, V[t[k]].y()), put(bin_stl, V[t[k]].z());
    put(bin_stl, std::uint16_t{0});
  }
  const std::pair<const char*, std::string> seeds[] = {
      {"octa.obj", obj.str()}, {"octa.stl", stl.str()}, {"octa_bin.stl", bin_stl},
      {"octa.ply", ply.str()}, {"octa_bin.ply", bin_ply}};
  test::Mutator mutate(20261224);
  for (const auto& [name, valid] : seeds) {
    SCOPED_TRACE(name);
    SurfaceMesh m;
    const fs::path p = temp(std::string("damaged_") + name);
    write(p, valid);
    ASSERT_TRUE(load_mesh(p, m).ok()) << "the undamaged seed must load";
    EXPECT_EQ(m.triangles.size(), T.size());
    const test::Outcomes n = test::try_damaged(mutate, valid, 400, [&](const std::string& damaged, int trial) {
      write(p, damaged);
      SurfaceMesh out;
      const Status st = load_mesh(p, out);
      if (st) {
        EXPECT_TRUE(validate_mesh(out).ok()) << validate_mesh(out).message() << " (trial " << trial << ")";
      } else {
        EXPECT_NE(st.message().find(p.filename().string()), std::string::npos) << st.message();
      }
      return st.ok();
    });
    EXPECT_GT(n.accepted, 0);
    EXPECT_GT(n.refused, 0);
  }
}

TEST(TissueSurface, ChunkVertexListsAreTheDistinctCornersOfEachChunk) {
  SurfaceMesh liver;
  ASSERT_TRUE(load_mesh(data("liver_openhelp_2052.stl"), liver, {0.001f, true}).ok());
  TissueSurface s;
  auto check = [&](const char* when) {
    SCOPED_TRACE(when);
    const std::size_t m = s.triangle_count(), K = TissueSurface::kChunk, chunks = (m + K - 1) / K;
    ASSERT_EQ(s.chunk_vertex_start().size(), chunks + 1);
    ASSERT_EQ(s.chunk_vertex_start().back(), s.chunk_vertices().size());
    std::size_t listed = 0;
    for (std::size_t c = 0; c < chunks; ++c) {
      std::vector<std::uint32_t> corners;
      for (std::size_t k = c * K; k < std::min(m, (c + 1) * K); ++k)
        for (std::uint32_t v : s.triangles()[s.spatial_order()[k]]) corners.push_back(v);
      std::sort(corners.begin(), corners.end());
      corners.erase(std::unique(corners.begin(), corners.end()), corners.end());
      std::vector<std::uint32_t> got(s.chunk_vertices().begin() + s.chunk_vertex_start()[c],
                                     s.chunk_vertices().begin() + s.chunk_vertex_start()[c + 1]);
      std::sort(got.begin(), got.end());
      ASSERT_EQ(got, corners) << "chunk " << c;
      listed += got.size();
    }
    // Sharing: far fewer entries than corners (a chunk of a closed organ is a compact patch).
    EXPECT_LT(listed, 3 * m / 2);
  };
  ASSERT_TRUE(s.set_mesh(liver).ok());
  check("first mesh");
  // A cut: every third triangle removed and the list reversed, so chunks change entirely.
  SurfaceMesh cut = liver;
  cut.triangles.clear();
  for (std::size_t t = 0; t < liver.triangles.size(); ++t)
    if (t % 3 != 0) cut.triangles.push_back(liver.triangles[liver.triangles.size() - 1 - t]);
  ASSERT_TRUE(s.set_mesh(cut).ok());
  check("after a cut");
}

// A still surface keeps its corners in spatial order (the detector reads them in sequence), a
// moving one none; they follow every update: at rest, moving, coming to rest, a refused update,
// a cut with previous positions (moving) and without (still).
TEST(TissueSurface, StillCornersFollowEveryUpdate) {
  SurfaceMesh liver;
  ASSERT_TRUE(load_mesh(data("liver_openhelp_2052.stl"), liver, {0.001f, true}).ok());
  TissueSurface s;
  auto check = [&](const char* when) {
    SCOPED_TRACE(when);
    const std::size_t m = s.triangle_count();
    if (!s.still()) {
      EXPECT_TRUE(s.still_corners().empty());
      EXPECT_TRUE(s.still_chunk_boxes().empty());
      return;
    }
    ASSERT_EQ(s.still_corners().size(), 3 * m);
    const std::size_t K = TissueSurface::kChunk;
    ASSERT_EQ(s.still_chunk_boxes().size(), (m + K - 1) / K);
    for (std::size_t c = 0; c < s.still_chunk_boxes().size(); ++c) {
      Aabb box;
      for (std::size_t k = c * K; k < std::min(m, (c + 1) * K); ++k)
        for (std::uint32_t v : s.triangles()[s.spatial_order()[k]]) box.extend(s.vertices()[v]);
      ASSERT_EQ(s.still_chunk_boxes()[c].lo, box.lo) << "chunk " << c;
      ASSERT_EQ(s.still_chunk_boxes()[c].hi, box.hi) << "chunk " << c;
    }
    for (std::size_t k = 0; k < m; ++k)
      for (int c = 0; c < 3; ++c) {
        const std::uint32_t v = s.triangles()[s.spatial_order()[k]][c];
        ASSERT_EQ(s.still_corners()[3 * k + c], s.vertices()[v]) << "triangle " << k << " corner " << c;
      }
  };
  ASSERT_TRUE(s.set_mesh(liver).ok());
  ASSERT_TRUE(s.still());
  check("first mesh");
  std::vector<Vec3f> moved = liver.vertices;
  for (std::size_t v = 0; v < moved.size(); ++v) moved[v] += Vec3f(0.001f * std::sin(float(v)), 0.0f, 0.002f);
  ASSERT_TRUE(s.set_positions(moved).ok());
  ASSERT_FALSE(s.still());
  check("moved");
  ASSERT_TRUE(s.set_positions(moved).ok());  // unchanged: at rest in the moved shape
  ASSERT_TRUE(s.still());
  check("at rest after a move");
  const std::uint64_t geometry = s.geometry_version();
  ASSERT_TRUE(s.set_positions(moved).ok());
  check("at rest twice");
  EXPECT_EQ(s.geometry_version(), geometry);
  EXPECT_TRUE(s.still());
  std::vector<Vec3f> bad = moved;
  bad[7].x() = std::nanf("");
  ASSERT_FALSE(s.set_positions(bad).ok());
  check("refused update");
  SurfaceMesh cut = liver;
  cut.triangles.resize(liver.triangles.size() / 2);
  ASSERT_TRUE(s.set_mesh(cut, moved).ok());
  ASSERT_FALSE(s.still());
  check("cut with previous positions");
  ASSERT_TRUE(s.set_positions(liver.vertices).ok());
  ASSERT_TRUE(s.still());
  check("at rest after the cut");
  cut.vertices = moved;
  ASSERT_TRUE(s.set_mesh(cut).ok());
  check("cut at rest");
}

// A triangle is skipped as degenerate only while it has zero area at both ends of the step; the
// flags follow the shapes through set_positions (which reuses the last shape's flatness).
TEST(TissueSurface, DegenerateOnlyWhileFlatAtBothEndsOfTheStep) {
  SurfaceMesh m;
  m.vertices = {Vec3f(0, 0, 0), Vec3f(1, 0, 0), Vec3f(2, 0, 0)};  // collinear: zero area
  m.triangles = {{0, 1, 2}};
  TissueSurface s;
  ASSERT_TRUE(s.set_mesh(m).ok());
  EXPECT_TRUE(s.degenerate(0));
  const std::vector<Vec3f> flat = m.vertices;
  std::vector<Vec3f> open = flat;
  open[1].y() = 0.5f;
  ASSERT_TRUE(s.set_positions(flat).ok());  // still flat, unchanged
  EXPECT_TRUE(s.degenerate(0));
  ASSERT_TRUE(s.set_positions(open).ok());  // flat -> open during this step
  EXPECT_FALSE(s.degenerate(0));
  ASSERT_TRUE(s.set_positions(open).ok());  // open, unchanged
  EXPECT_FALSE(s.degenerate(0));
  ASSERT_TRUE(s.set_positions(flat).ok());  // open -> flat
  EXPECT_FALSE(s.degenerate(0));
  EXPECT_EQ(s.degenerate_count(), 0u);
  ASSERT_TRUE(s.set_positions(flat).ok());  // flat at both ends
  EXPECT_TRUE(s.degenerate(0));
  EXPECT_EQ(s.degenerate_count(), 1u);
  // set_mesh with previous positions: open before, flat now.
  ASSERT_TRUE(s.set_mesh(m, open).ok());
  EXPECT_FALSE(s.degenerate(0));
}

// The flatness pass runs on the surface's threads for large meshes: one thread and two give the
// same flags and count over a sequence of shapes, and the count is that of the flags.
TEST(TissueSurface, DegenerateFlagsDoNotDependOnTheThreadCount) {
  SurfaceMesh m;
  const int n = 12000;
  for (int k = 0; k < n; ++k) {
    const float x = static_cast<float>(k);
    const std::uint32_t v = static_cast<std::uint32_t>(m.vertices.size());
    // Every third triangle collinear (flat), the others open.
    m.vertices.insert(m.vertices.end(), {Vec3f(x, 0, 0), Vec3f(x + 1, 0, 0), Vec3f(x + 2, k % 3 == 0 ? 0.0f : 0.5f, 0)});
    m.triangles.push_back({v, v + 1, v + 2});
  }
  TissueSurface one, two;
  one.set_threads(1);
  two.set_threads(2);
  ASSERT_TRUE(one.set_mesh(m).ok());
  ASSERT_TRUE(two.set_mesh(m).ok());
  std::vector<Vec3f> shape = m.vertices;
  auto expect_same = [&](const char* when, std::size_t expected) {
    SCOPED_TRACE(when);
    std::size_t flagged = 0;
    for (int k = 0; k < n; ++k) {
      ASSERT_EQ(one.degenerate(k), two.degenerate(k)) << "triangle " << k;
      flagged += two.degenerate(k);
    }
    EXPECT_EQ(two.degenerate_count(), flagged);
    EXPECT_EQ(one.degenerate_count(), flagged);
    EXPECT_EQ(flagged, expected);
  };
  expect_same("set_mesh", n / 3);
  ASSERT_TRUE(one.set_positions(shape).ok());
  ASSERT_TRUE(two.set_positions(shape).ok());
  expect_same("unchanged", n / 3);
  // The flat ones open, every fifth open one flattens: none flat at both ends of the step.
  for (int k = 0; k < n; ++k) shape[3 * k + 2].y() = k % 3 == 0 ? 0.5f : (k % 5 == 0 ? 0.0f : 0.5f);
  ASSERT_TRUE(one.set_positions(shape).ok());
  ASSERT_TRUE(two.set_positions(shape).ok());
  expect_same("moved", 0);
  std::size_t flat_now = 0;
  for (int k = 0; k < n; ++k) flat_now += k % 3 != 0 && k % 5 == 0;
  ASSERT_TRUE(one.set_positions(shape).ok());
  ASSERT_TRUE(two.set_positions(shape).ok());
  expect_same("at rest", flat_now);
}

TEST(TissueSurface, FlatMeansAreaBelowAMillionthOfAMillionthOfTheSquaredLongestEdge) {
  // A triangle (0,0,0) (1,0,0) (2,d,0): |ab x ac|^2 = d^2 against 1e-24 (longest edge^2)^2 = 1.6e-23,
  // so it is flat up to d = 4e-12. Near that threshold the decision is the double-precision
  // one, whatever a cheaper first test does.
  for (const auto& [d, flat] : {std::pair{1e-12f, true}, std::pair{3e-12f, true}, std::pair{1e-10f, false},
                                std::pair{1e-6f, false}, std::pair{1e-3f, false}}) {
    SurfaceMesh m;
    m.vertices = {Vec3f(0, 0, 0), Vec3f(1, 0, 0), Vec3f(2, d, 0)};
    m.triangles = {{0, 1, 2}};
    TissueSurface s;
    ASSERT_TRUE(s.set_mesh(m).ok());
    EXPECT_EQ(s.degenerate(0), flat) << "d = " << d;
  }
}
