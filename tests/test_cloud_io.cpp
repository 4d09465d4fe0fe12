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
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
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
  // The points come in the canonical (Z-order) order; input_index is a permutation that
  // names each one's row.
  std::vector<std::size_t> rows = in.input_index;
  std::sort (rows.begin (), rows.end ());
  for (std::size_t i = 0; i < 500; ++i)
    ASSERT_EQ (rows[i], i);
  for (std::size_t i = 0; i < 500; ++i) {
    const std::size_t r = in.input_index[i];
    EXPECT_EQ ((*in.cloud)[i].x, s[r].x);
    EXPECT_NEAR ((*in.cloud)[i].getNormalVector3fMap ().dot (s[r].getNormalVector3fMap ()), 1.0f, 1e-6f);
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

  std::ofstream (dir.file ("cloud.foo")) << "1 2 3\n";
  EXPECT_NE (problemOf (dir.file ("cloud.foo")).find ("unknown file extension '.foo'"), std::string::npos);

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

// ---------------------------------------------------------------- hardening

namespace
{
/** Writes the wavy sheet as text rows through `row (x, y, z)`. */
template <typename Row>
void
writeRows (const std::string& path, const std::string& head, const pcl::PointCloud<pcl::PointXYZ>& c, Row row)
{
  std::ofstream out (path);
  out << head;
  for (const auto& p : c)
    out << row (p) << "\n";
}

std::string
fmt (double v)
{
  char buf[64];
  std::snprintf (buf, sizeof buf, "%.9f", v);
  return buf;
}
} // namespace

TEST (CloudIo, XyzTextLoadsInOrderWithCommentsHeadersAndSeparators)
{
  ScratchDir dir ("io");
  const auto sheet = wavySheet (30, 5);
  // Space-separated with a comment block, a column-name line and extra columns.
  writeRows (dir.file ("a.xyz"), "# exported by a scanner\n// another comment\nX Y Z Intensity\n", sheet,
             [] (const pcl::PointXYZ& p) { return fmt (p.x) + " " + fmt (p.y) + "\t" + fmt (p.z) + " 17 3"; });
  // Comma-separated, CRLF line ends, blank lines.
  writeRows (dir.file ("b.txt"), "\r\n", sheet,
             [] (const pcl::PointXYZ& p) { return fmt (p.x) + "," + fmt (p.y) + "," + fmt (p.z) + "\r\n"; });
  // A .pts file: the point count first, then x y z intensity r g b.
  writeRows (dir.file ("c.pts"), std::to_string (sheet.size ()) + "\n", sheet,
             [] (const pcl::PointXYZ& p) { return fmt (p.x) + " " + fmt (p.y) + " " + fmt (p.z) + " -1200 90 90 90"; });
  for (const char* name : {"a.xyz", "b.txt", "c.pts"}) {
    const LoadedCloud in = loadCloud (dir.file (name));
    ASSERT_EQ (in.cloud->size (), sheet.size ()) << name;
    EXPECT_EQ (in.num_input_points, sheet.size ()) << name;
    EXPECT_FALSE (in.normals_from_file) << name;
    EXPECT_TRUE (in.offset.isZero ()) << name;
    for (std::size_t i = 0; i < sheet.size (); ++i) {
      const std::size_t r = in.input_index[i];
      ASSERT_LT (r, sheet.size ());
      ASSERT_NEAR ((*in.cloud)[i].x, sheet[r].x, 1e-6f) << name << " " << i;
      ASSERT_NEAR ((*in.cloud)[i].z, sheet[r].z, 1e-6f) << name << " " << i;
    }
  }
}

TEST (CloudIo, XyzTextSixColumnsAreNormalsOnlyWhenUnit)
{
  ScratchDir dir ("io");
  const auto s = sphere (500, 2.0f);
  std::ofstream normals (dir.file ("n.xyz")), colours (dir.file ("rgb.xyz"));
  for (const auto& p : s) {
    normals << p.x << " " << p.y << " " << p.z << " " << p.normal_x << " " << p.normal_y << " " << p.normal_z << "\n";
    colours << p.x << " " << p.y << " " << p.z << " 200 10 10\n";
  }
  normals.close ();
  colours.close ();
  const LoadedCloud n = loadCloud (dir.file ("n.xyz"));
  EXPECT_TRUE (n.normals_from_file);
  for (std::size_t i = 0; i < s.size (); ++i)
    ASSERT_GT ((*n.cloud)[i].getNormalVector3fMap ().dot (s[n.input_index[i]].getNormalVector3fMap ()), 0.999f);
  const LoadedCloud c = loadCloud (dir.file ("rgb.xyz"));
  EXPECT_FALSE (c.normals_from_file);
  ASSERT_EQ (c.cloud->size (), s.size ());
}

TEST (CloudIo, XyzTextBadRowsNameTheFileAndLine)
{
  ScratchDir dir ("io");
  std::string rows;
  for (int i = 0; i < 40; ++i)
    rows += std::to_string (i % 7) + " " + std::to_string (i / 7) + " " + std::to_string ((i * 3) % 5) + "\n";
  std::ofstream (dir.file ("word.xyz")) << "# c\n" << rows << "1.0 2.0 abc\n" << rows;
  std::ofstream (dir.file ("short.xyz")) << rows << "1.0 2.0\n";
  std::ofstream (dir.file ("comments.xyz")) << "# only\n# comments\n\n";
  std::ofstream (dir.file ("header_only.txt")) << "x y z\n";
  const std::string word = problemOf (dir.file ("word.xyz"));
  EXPECT_NE (word.find ("line 42"), std::string::npos) << word;
  EXPECT_NE (word.find ("'abc' is not a number"), std::string::npos) << word;
  const std::string shortp = problemOf (dir.file ("short.xyz"));
  EXPECT_NE (shortp.find ("line 41"), std::string::npos) << shortp;
  EXPECT_NE (shortp.find ("at least 3 numbers"), std::string::npos) << shortp;
  EXPECT_NE (problemOf (dir.file ("comments.xyz")).find ("empty"), std::string::npos);
  EXPECT_NE (problemOf (dir.file ("header_only.txt")).find ("empty"), std::string::npos);
  // Binary garbage with a text extension is a clean error too.
  std::ofstream (dir.file ("bin.xyz"), std::ios::binary) << std::string ("\x01\x02\x00\xff\xfe garbage", 14);
  EXPECT_FALSE (problemOf (dir.file ("bin.xyz")).empty ());
}

TEST (CloudIo, GeoreferencedCoordinatesKeepMillimetres)
{
  ScratchDir dir ("io");
  // A 40 × 40 grid 1 mm apart at UTM-like offsets (x 5e5 m, y 5.4e6 m); z small.
  // In float, 500000.001 − 500000.000 is 0 or 0.03125: the offset must be taken in double.
  const double x0 = 512345.25, y0 = 5412345.5, z0 = 42.0;
  const int n = 40;
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      pts.emplace_back (x0 + 0.001 * i, y0 + 0.001 * j, z0 + 0.0002 * std::sin (0.3 * i + 0.2 * j));
  {
    std::ofstream xyz (dir.file ("geo.xyz"));
    std::ofstream pcd (dir.file ("geo.pcd"));
    std::ofstream ply (dir.file ("geo.ply"));
    pcd << "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z intensity\nSIZE 8 8 8 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH "
        << pts.size () << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << pts.size () << "\nDATA ascii\n";
    ply << "ply\nformat ascii 1.0\nelement vertex " << pts.size ()
        << "\nproperty double x\nproperty double y\nproperty double z\nproperty uchar red\nproperty uchar green\n"
           "property uchar blue\nend_header\n";
    for (const auto& p : pts) {
      xyz << fmt (p.x ()) << " " << fmt (p.y ()) << " " << fmt (p.z ()) << "\n";
      pcd << fmt (p.x ()) << " " << fmt (p.y ()) << " " << fmt (p.z ()) << " 7\n";
      ply << fmt (p.x ()) << " " << fmt (p.y ()) << " " << fmt (p.z ()) << " 1 2 3\n";
    }
  }
  for (const char* name : {"geo.xyz", "geo.pcd", "geo.ply"}) {
    const LoadedCloud in = loadCloud (dir.file (name));
    ASSERT_EQ (in.cloud->size (), pts.size ()) << name;
    // The offset is the bounding-box centre; file position = cloud position + offset.
    EXPECT_NEAR (in.offset.x (), x0 + 0.001 * (n - 1) / 2, 1e-6) << name;
    EXPECT_NEAR (in.offset.y (), y0 + 0.001 * (n - 1) / 2, 1e-6) << name;
    // The cloud is in the canonical order: at[r] is the point of file row r.
    std::vector<std::size_t> at (pts.size ());
    for (std::size_t i = 0; i < pts.size (); ++i)
      at[in.input_index[i]] = i;
    double worst_step = 0.0, worst_abs = 0.0;
    for (std::size_t k = 0; k < pts.size (); ++k) {
      const Eigen::Vector3d back = (*in.cloud)[at[k]].getVector3fMap ().cast<double> () + in.offset;
      worst_abs = std::max (worst_abs, (back - pts[k]).norm ());
      if (k + 1 < pts.size () && (k + 1) % n != 0) {
        const double step =
            ((*in.cloud)[at[k + 1]].getVector3fMap () - (*in.cloud)[at[k]].getVector3fMap ()).cast<double> ().norm ();
        worst_step = std::max (worst_step, std::abs (step - std::hypot (0.001, pts[k + 1].z () - pts[k].z ())));
      }
    }
    EXPECT_LT (worst_abs, 1e-7) << name;  // float ulp at 0.02 m is 2e-9
    EXPECT_LT (worst_step, 1e-7) << name; // neighbours stay 1 mm apart
    EXPECT_NEAR (in.scale.spacing, 0.001, 1e-5) << name;
  }
}

TEST (CloudIo, OffsetOnlyForFarCoordinates)
{
  ScratchDir dir ("io");
  // A 1 m object 50 m from the origin: not georeferenced, left alone.
  auto near = positions (sphere (400, 0.5f, Eigen::Vector3f (50, 20, 3)));
  pcl::io::savePCDFileBinary (dir.file ("near.pcd"), near);
  EXPECT_TRUE (loadCloud (dir.file ("near.pcd")).offset.isZero ());
  // 2e4 from the origin (beyond the 1e4 absolute threshold), in float: recentred.
  auto far = positions (sphere (400, 10.0f, Eigen::Vector3f (2e4f, 0, 0)));
  pcl::io::savePCDFileBinary (dir.file ("far.pcd"), far);
  const LoadedCloud in = loadCloud (dir.file ("far.pcd"));
  EXPECT_NEAR (in.offset.x (), 2e4, 0.01);
  for (std::size_t i = 0; i < far.size (); ++i)
    ASSERT_NEAR ((*in.cloud)[i].x + in.offset.x (), far[in.input_index[i]].x, 1e-3);
  // Tiny extent far away relative to it (1 mm object at 5 m): recentred (> 1e3 × extent).
  auto tiny = positions (sphere (400, 0.0005f, Eigen::Vector3f (5, 0, 0)));
  pcl::io::savePCDFileBinary (dir.file ("tiny.pcd"), tiny);
  EXPECT_GT (loadCloud (dir.file ("tiny.pcd")).offset.norm (), 4.0);
}

TEST (CloudIo, PlyWithColoursAndExtraPropertiesAndPcdWithIntensityOrRgbaLoad)
{
  ScratchDir dir ("io");
  const auto s = sphere (600, 1.0f);
  // PLY: colours, alpha, a quality property, normals named nx ny nz; ASCII and binary.
  pcl::PointCloud<pcl::PointXYZRGBNormal> rgbn;
  pcl::PointCloud<pcl::PointXYZI> xyzi;
  pcl::PointCloud<pcl::PointXYZRGBA> rgba;
  for (const auto& p : s) {
    pcl::PointXYZRGBNormal q;
    q.getVector3fMap () = p.getVector3fMap ();
    q.getNormalVector3fMap () = p.getNormalVector3fMap ();
    q.r = 10;
    q.g = 200;
    q.b = 30;
    rgbn.push_back (q);
    pcl::PointXYZI r;
    r.getVector3fMap () = p.getVector3fMap ();
    r.intensity = 1234.5f;
    xyzi.push_back (r);
    pcl::PointXYZRGBA t;
    t.getVector3fMap () = p.getVector3fMap ();
    t.rgba = 0x80ff0000u;
    rgba.push_back (t);
  }
  pcl::io::savePLYFileASCII (dir.file ("rgbn_ascii.ply"), rgbn);
  pcl::io::savePLYFileBinary (dir.file ("rgbn_bin.ply"), rgbn);
  pcl::io::savePCDFileBinaryCompressed (dir.file ("xyzi.pcd"), xyzi);
  pcl::io::savePCDFileASCII (dir.file ("rgba.pcd"), rgba);
  {
    // A hand-written PLY as CloudCompare/MeshLab write them: uchar colours with alpha,
    // a float "scalar_Intensity", nx ny nz, and an (empty) face element.
    std::ofstream ply (dir.file ("extra.ply"));
    ply << "ply\nformat ascii 1.0\ncomment written by hand\nelement vertex " << s.size ()
        << "\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\n"
           "property float nz\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n"
           "property float scalar_Intensity\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n";
    for (const auto& p : s)
      ply << p.x << " " << p.y << " " << p.z << " " << p.normal_x << " " << p.normal_y << " " << p.normal_z
          << " 255 0 0 255 0.5\n";
  }
  for (const char* name : {"rgbn_ascii.ply", "rgbn_bin.ply", "xyzi.pcd", "rgba.pcd", "extra.ply"}) {
    SCOPED_TRACE (name);
    const LoadedCloud in = loadCloud (dir.file (name));
    ASSERT_EQ (in.cloud->size (), s.size ());
    const bool with_normals = std::string (name).find ("rgbn") == 0 || std::string (name) == "extra.ply";
    EXPECT_EQ (in.normals_from_file, with_normals);
    for (std::size_t i = 0; i < s.size (); ++i) {
      const auto& q = s[in.input_index[i]];
      ASSERT_NEAR ((*in.cloud)[i].x, q.x, 1e-4f);
      ASSERT_NEAR ((*in.cloud)[i].y, q.y, 1e-4f);
      ASSERT_NEAR ((*in.cloud)[i].z, q.z, 1e-4f);
      ASSERT_GT ((*in.cloud)[i].getNormalVector3fMap ().dot (q.getNormalVector3fMap ()), 0.99f);
    }
  }
}

TEST (CloudIo, RealScansLoad)
{
  // Every real capture in ../shared/real (SOURCES.md there) loads: PLY x y z only, PLY
  // with colours, meshes, binary-compressed organized PCD with rgb/rgba/label, NUIST PCD
  // with intensity. Skipped where the folder is absent; $PCL_SUBSYM_REAL_DIR overrides it
  // (for worktrees that do not sit beside ../shared).
  const char* env = std::getenv ("PCL_SUBSYM_REAL_DIR");
  const std::filesystem::path real (env && *env ? env : PCL_SUBSYM_REAL_DIR);
  if (!std::filesystem::is_directory (real))
    GTEST_SKIP () << "no " << real;
  std::size_t files = 0;
  for (const auto& e : std::filesystem::directory_iterator (real)) {
    const std::string ext = e.path ().extension ().string ();
    if (!e.is_regular_file () || (ext != ".pcd" && ext != ".ply"))
      continue;
    SCOPED_TRACE (e.path ().string ());
    ++files;
    LoadedCloud in;
    ASSERT_NO_THROW (in = loadCloud (e.path ().string ()));
    EXPECT_GT (in.cloud->size (), 300u);
    EXPECT_EQ (in.cloud->size () + in.num_dropped, in.num_input_points);
    EXPECT_GT (in.scale.spacing, 0.0);
    std::cout << "[ loaded ] " << e.path ().filename ().string () << ": " << in.cloud->size () << " of "
              << in.num_input_points << " points, offset (" << in.offset.transpose () << ")" << std::endl;
    for (const auto& p : *in.cloud)
      ASSERT_TRUE (p.getVector3fMap ().allFinite () && std::abs (p.getNormalVector3fMap ().norm () - 1.0f) < 1e-3f);
  }
  EXPECT_GE (files, 10u);
}
