/*
 * Stage 0: loadCloud, estimateNormals, computeScale, checkDegenerate.
 */
#include <gtest/gtest.h>

#include "tool_runner.h"

#include <pcl_subsym/io/cloud_io.h>

#include <pcl/io/obj_io.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>

#include <cmath>
#include <fstream>
#include <random>

using namespace pcl_subsym;
using pcl_subsym::test::ScratchDir;

namespace
{
/** Fibonacci sphere with outward normals. */
pcl::PointCloud<pcl::PointNormal>
sphere (std::size_t n, float r, const Eigen::Vector3f& c = Eigen::Vector3f::Zero ())
{
  pcl::PointCloud<pcl::PointNormal> cloud;
  const double golden = M_PI * (3.0 - std::sqrt (5.0));
  for (std::size_t i = 0; i < n; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / n;
    const double rho = std::sqrt (1.0 - z * z);
    const double phi = golden * i;
    pcl::PointNormal p;
    p.normal_x = static_cast<float> (rho * std::cos (phi));
    p.normal_y = static_cast<float> (rho * std::sin (phi));
    p.normal_z = static_cast<float> (z);
    p.getVector3fMap () = c + r * p.getNormalVector3fMap ();
    p.curvature = 0;
    cloud.push_back (p);
  }
  return cloud;
}

pcl::PointCloud<pcl::PointXYZ>
positions (const pcl::PointCloud<pcl::PointNormal>& in)
{
  pcl::PointCloud<pcl::PointXYZ> out;
  for (const auto& p : in)
    out.push_back (pcl::PointXYZ (p.x, p.y, p.z));
  return out;
}

/** A wavy sheet z = 0.1 sin(3x) cos(2y) on a jittered grid: an open surface seen from one side. */
pcl::PointCloud<pcl::PointXYZ>
wavySheet (int n, unsigned seed)
{
  std::mt19937 rng (seed);
  std::uniform_real_distribution<float> jitter (-0.3f, 0.3f);
  pcl::PointCloud<pcl::PointXYZ> out;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const float x = (i + jitter (rng)) / n, y = (j + jitter (rng)) / n;
      out.push_back (pcl::PointXYZ (x, y, 0.1f * std::sin (3 * x) * std::cos (2 * y)));
    }
  return out;
}
} // namespace

TEST (LoadCloud, PcdWithNormalsKeepsThemAndTheOrder)
{
  ScratchDir dir ("io");
  const auto s = sphere (500, 2.0f);
  pcl::io::savePCDFileBinary (dir.file ("s.pcd"), s);
  const LoadedCloud in = loadCloud (dir.file ("s.pcd"));
  ASSERT_EQ (in.cloud->size (), 500u);
  EXPECT_TRUE (in.normals_from_file);
  EXPECT_EQ (in.num_input_points, 500u);
  EXPECT_EQ (in.num_dropped, 0u);
  for (std::size_t i = 0; i < 500; ++i) {
    EXPECT_EQ (in.input_index[i], i);
    EXPECT_EQ ((*in.cloud)[i].x, s[i].x);
    EXPECT_NEAR ((*in.cloud)[i].getNormalVector3fMap ().dot (s[i].getNormalVector3fMap ()), 1.0f, 1e-6f);
  }
  EXPECT_NEAR (in.scale.diagonal, 4.0 * std::sqrt (3.0), 0.05);
  EXPECT_NEAR (in.scale.longest_side, 4.0, 0.02);
}

TEST (LoadCloud, EstimatedNormalsOnASpherePointOutward)
{
  ScratchDir dir ("io");
  const Eigen::Vector3f c (10, -5, 3);
  pcl::io::savePCDFileBinary (dir.file ("s.pcd"), positions (sphere (3000, 1.5f, c)));
  const LoadedCloud in = loadCloud (dir.file ("s.pcd"));
  ASSERT_FALSE (in.normals_from_file);
  std::size_t outward = 0;
  for (const auto& p : *in.cloud) {
    const Eigen::Vector3f radial = (p.getVector3fMap () - c).normalized ();
    EXPECT_NEAR (p.getNormalVector3fMap ().norm (), 1.0f, 1e-4f);
    outward += p.getNormalVector3fMap ().dot (radial) > 0.99f;
  }
  EXPECT_EQ (outward, in.cloud->size ());
}

TEST (LoadCloud, EstimatedNormalsOnAnOpenSheetAreConsistent)
{
  ScratchDir dir ("io");
  pcl::io::savePCDFileBinary (dir.file ("w.pcd"), wavySheet (60, 3));
  const LoadedCloud in = loadCloud (dir.file ("w.pcd"));
  std::size_t up = 0;
  for (const auto& p : *in.cloud)
    up += p.normal_z > 0;
  // One side or the other, but every point on the same side: propagation, no flips.
  EXPECT_TRUE (up == 0 || up == in.cloud->size ()) << up << " of " << in.cloud->size ();
}

TEST (LoadCloud, OrganizedCloudIsOrientedTowardItsSensor)
{
  ScratchDir dir ("io");
  // A 40x30 range image of the plane z = 2 seen from the origin (the sensor origin).
  pcl::PointCloud<pcl::PointXYZ> img (40, 30);
  for (int v = 0; v < 30; ++v)
    for (int u = 0; u < 40; ++u)
      img.at (u, v) = pcl::PointXYZ ((u - 20) * 0.05f, (v - 15) * 0.05f, 2.0f + 0.01f * std::sin (u * 0.3f));
  pcl::io::savePCDFileBinary (dir.file ("img.pcd"), img);
  const LoadedCloud in = loadCloud (dir.file ("img.pcd"));
  for (const auto& p : *in.cloud)
    EXPECT_LT (p.normal_z, 0.0f);
}

TEST (LoadCloud, NonFinitePointsAreDroppedAndMappedBack)
{
  ScratchDir dir ("io");
  auto s = sphere (400, 1.0f);
  const float nan = std::numeric_limits<float>::quiet_NaN ();
  for (std::size_t i = 0; i < s.size (); i += 7)
    s[i].x = (i % 2) ? nan : std::numeric_limits<float>::infinity ();
  s.is_dense = false;
  pcl::io::savePCDFileBinary (dir.file ("s.pcd"), s);
  const LoadedCloud in = loadCloud (dir.file ("s.pcd"));
  const std::size_t dropped = (400 + 6) / 7;
  EXPECT_EQ (in.num_dropped, dropped);
  EXPECT_EQ (in.num_input_points, 400u);
  ASSERT_EQ (in.cloud->size (), 400u - dropped);
  for (std::size_t i = 0; i < in.cloud->size (); ++i) {
    ASSERT_LT (in.input_index[i], 400u);
    EXPECT_NE (in.input_index[i] % 7, 0u);
    EXPECT_EQ ((*in.cloud)[i].y, s[in.input_index[i]].y);
  }
}

TEST (LoadCloud, PlyMeshKeepsFacesAndObjLoads)
{
  ScratchDir dir ("io");
  // An octahedron-ish mesh: a subdivided cube surface would be more work than it proves.
  pcl::PolygonMesh mesh;
  pcl::PointCloud<pcl::PointXYZ> v;
  const int n = 12;
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= n; ++j)
      v.push_back (pcl::PointXYZ (float (i) / n, float (j) / n, 0.05f * std::sin (float (i + j))));
  pcl::toPCLPointCloud2 (v, mesh.cloud);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      pcl::Vertices a, b;
      const int k = i * (n + 1) + j;
      a.vertices = {k, k + 1, k + n + 1};
      b.vertices = {k + 1, k + n + 2, k + n + 1};
      mesh.polygons.push_back (a);
      mesh.polygons.push_back (b);
    }
  pcl::io::savePLYFileBinary (dir.file ("m.ply"), mesh);
  pcl::io::saveOBJFile (dir.file ("m.obj"), mesh);
  for (const char* name : {"m.ply", "m.obj"}) {
    const LoadedCloud in = loadCloud (dir.file (name));
    EXPECT_EQ (in.cloud->size (), v.size ()) << name;
    EXPECT_EQ (in.polygons.size (), mesh.polygons.size ()) << name;
  }
}

TEST (LoadCloud, ScaleIsUnitFree)
{
  ScratchDir dir ("io");
  const auto s = sphere (2000, 1.0f);
  auto big = s;
  for (auto& p : big)
    p.getVector3fMap () *= 1000.0f;
  const ScaleInfo a = computeScale (s), b = computeScale (big);
  EXPECT_NEAR (b.diagonal / a.diagonal, 1000.0, 1e-3);
  EXPECT_NEAR (b.spacing / a.spacing, 1000.0, 1e-2);
  // Fibonacci sphere of 2000 points: spacing about sqrt(4 pi / 2000) ~ 0.079.
  EXPECT_NEAR (a.spacing, std::sqrt (4.0 * M_PI / 2000.0), 0.02);
}

namespace
{
std::string
problemOf (const std::string& path, const LoadOptions& opt = LoadOptions ())
{
  try {
    loadCloud (path, opt);
  }
  catch (const InputError& e) {
    EXPECT_EQ (e.file (), path);
    EXPECT_EQ (std::string (e.what ()).rfind (path + ": ", 0), 0u) << e.what ();
    return e.problem ();
  }
  return "";
}
} // namespace

TEST (LoadCloud, BadInputIsReportedByFileAndProblem)
{
  ScratchDir dir ("io");
  EXPECT_NE (problemOf (dir.file ("missing.pcd")).find ("no such file"), std::string::npos);
  EXPECT_NE (problemOf (dir.path ().string ()).find ("directory"), std::string::npos);

  std::ofstream (dir.file ("cloud.txt")) << "1 2 3\n";
  EXPECT_NE (problemOf (dir.file ("cloud.txt")).find ("unknown file extension '.txt'"), std::string::npos);

  std::ofstream (dir.file ("zero.pcd"));
  EXPECT_NE (problemOf (dir.file ("zero.pcd")).find ("empty"), std::string::npos);

  std::ofstream (dir.file ("garbage.pcd")) << "this is not a point cloud\n\x01\x02\x03";
  EXPECT_FALSE (problemOf (dir.file ("garbage.pcd")).empty ());
  std::ofstream (dir.file ("garbage.ply")) << "ply\nformat nonsense\n";
  EXPECT_FALSE (problemOf (dir.file ("garbage.ply")).empty ());
  std::ofstream (dir.file ("garbage.obj")) << "v 1 2\nf 1 2 3 9\nnonsense\n";
  EXPECT_FALSE (problemOf (dir.file ("garbage.obj")).empty ());

  // Truncated binary and ASCII PCD, truncated binary PLY.
  const auto s = sphere (1000, 1.0f);
  pcl::io::savePCDFileBinary (dir.file ("full.pcd"), s);
  pcl::io::savePCDFileASCII (dir.file ("full_ascii.pcd"), s);
  pcl::io::savePLYFileBinary (dir.file ("full.ply"), s);
  for (const char* name : {"full.pcd", "full_ascii.pcd", "full.ply"}) {
    const std::string data = test::readAll (dir.file (name));
    const std::string cut = dir.file (std::string ("cut_") + name);
    std::ofstream (cut, std::ios::binary) << data.substr (0, data.size () / 2);
    EXPECT_NE (problemOf (cut).find ("truncated"), std::string::npos) << name << ": " << problemOf (cut);
  }

  // No finite points at all, and too few.
  pcl::PointCloud<pcl::PointXYZ> empty;
  pcl::io::savePCDFileASCII (dir.file ("nopoints.pcd"), empty);
  EXPECT_NE (problemOf (dir.file ("nopoints.pcd")).find ("empty"), std::string::npos);
  pcl::PointCloud<pcl::PointXYZ> nan_only;
  nan_only.push_back (pcl::PointXYZ (NAN, 0, 0));
  nan_only.is_dense = false;
  pcl::io::savePCDFileASCII (dir.file ("nanonly.pcd"), nan_only);
  EXPECT_NE (problemOf (dir.file ("nanonly.pcd")).find ("empty"), std::string::npos);
  auto few = positions (sphere (5, 1.0f));
  pcl::io::savePCDFileASCII (dir.file ("few.pcd"), few);
  EXPECT_NE (problemOf (dir.file ("few.pcd")).find ("only 5 finite points"), std::string::npos);

  // Degenerate geometry.
  pcl::PointCloud<pcl::PointXYZ> same, line;
  for (int i = 0; i < 100; ++i) {
    same.push_back (pcl::PointXYZ (3.25f, -1.5f, 1e4f));
    line.push_back (pcl::PointXYZ (1.0f + 0.5f * i, 2.0f + 0.25f * i, -3.0f - 1.0f * i));
  }
  pcl::io::savePCDFileBinary (dir.file ("same.pcd"), same);
  pcl::io::savePCDFileBinary (dir.file ("line.pcd"), line);
  EXPECT_NE (problemOf (dir.file ("same.pcd")).find ("coincide"), std::string::npos);
  EXPECT_NE (problemOf (dir.file ("line.pcd")).find ("one line"), std::string::npos);

  // A file without coordinates.
  pcl::PointCloud<pcl::Normal> normals_only;
  for (int i = 0; i < 50; ++i)
    normals_only.push_back (pcl::Normal (0, 0, 1));
  pcl::io::savePCDFileBinary (dir.file ("noxyz.pcd"), normals_only);
  EXPECT_NE (problemOf (dir.file ("noxyz.pcd")).find ("no x, y, z"), std::string::npos);
}

TEST (LoadCloud, AFlatButTwoDimensionalCloudIsAccepted)
{
  ScratchDir dir ("io");
  pcl::PointCloud<pcl::PointXYZ> plane;
  for (int i = 0; i < 20; ++i)
    for (int j = 0; j < 20; ++j)
      plane.push_back (pcl::PointXYZ (i * 0.1f, j * 0.1f, 0.0f));
  pcl::io::savePCDFileBinary (dir.file ("plane.pcd"), plane);
  const LoadedCloud in = loadCloud (dir.file ("plane.pcd"));
  EXPECT_EQ (in.cloud->size (), 400u);
  for (const auto& p : *in.cloud)
    EXPECT_NEAR (std::abs (p.normal_z), 1.0f, 1e-4f);
}
