/*
 * pcl_subsym_features: its files, their fields and their consistency.
 */
#include <gtest/gtest.h>

#include "tool_runner.h"

#include <pcl_subsym/io/json_util.h>
#include <pcl_subsym/point_types.h>

#include <nlohmann/json.hpp>

#include <pcl/PCLPointCloud2.h>
#include <pcl/io/pcd_io.h>

#include <cmath>
#include <filesystem>
#include <sstream>

using namespace pcl_subsym;
using namespace pcl_subsym::test;

namespace
{
std::vector<std::string>
fieldNames (const std::string& pcd)
{
  pcl::PCLPointCloud2 blob;
  EXPECT_EQ (pcl::io::loadPCDFile (pcd, blob), 0) << pcd;
  std::vector<std::string> names;
  for (const auto& f : blob.fields)
    names.push_back (f.name);
  return names;
}
} // namespace

TEST (FeaturesTool, WritesTheSpecFilesOnTheFacadeSample)
{
  ScratchDir dir ("features");
  const std::string input = std::string (PCL_SUBSYM_SOURCE_DIR) + "/sample_clouds/facade_clean.pcd";
  const std::string out = dir.file ("out");
  const RunResult r = runTool ("pcl_subsym_features", quote (input) + " -o " + quote (out));
  ASSERT_EQ (r.exit_code, 0) << r.err;

  pcl::PointCloud<pcl::PointXYZ> in;
  ASSERT_EQ (pcl::io::loadPCDFile (input, in), 0);

  // curvature.pcd: one row per input point, in order, the documented fields.
  EXPECT_EQ (fieldNames (out + "/curvature.pcd"),
             (std::vector<std::string>{"x", "y", "z", "kmax", "kmin", "dx", "dy", "dz"}));
  pcl::PointCloud<PointSignedCurvature> curvature;
  ASSERT_EQ (pcl::io::loadPCDFile (out + "/curvature.pcd", curvature), 0);
  ASSERT_EQ (curvature.size (), in.size ());
  std::size_t valid = 0;
  for (std::size_t i = 0; i < in.size (); ++i) {
    EXPECT_EQ (curvature[i].x, in[i].x);
    if (std::isfinite (curvature[i].kmax)) {
      ++valid;
      EXPECT_GE (std::abs (curvature[i].kmax), std::abs (curvature[i].kmin));
      EXPECT_NEAR (Eigen::Vector3f (curvature[i].dx, curvature[i].dy, curvature[i].dz).norm (), 1.0f, 1e-3f);
    }
  }
  EXPECT_GT (valid, in.size () * 99 / 100);

  // graph.json: degrees count edge ends, lengths are polyline lengths.
  const nlohmann::ordered_json graph = json::parseFile (out + "/graph.json");
  const auto& nodes = json::array (graph.at ("nodes"));
  const auto& edges = json::array (graph.at ("edges"));
  ASSERT_GT (edges.size (), 15u); // at least one crease loop per window
  std::vector<int> ends (nodes.size (), 0);
  for (std::size_t e = 0; e < edges.size (); ++e) {
    const auto& edge = edges[e];
    EXPECT_EQ (json::asInt (edge.at ("id")), static_cast<long long> (e));
    const auto s = json::asInt (edge.at ("source")), t = json::asInt (edge.at ("target"));
    ASSERT_GE (s, 0);
    ASSERT_LT (s, static_cast<long long> (nodes.size ()));
    ASSERT_GE (t, 0);
    ASSERT_LT (t, static_cast<long long> (nodes.size ()));
    ++ends[s];
    ++ends[t];
    const auto& poly = json::array (edge.at ("polyline"));
    ASSERT_GE (poly.size (), 2u);
    double length = 0.0;
    for (std::size_t k = 1; k < poly.size (); ++k) {
      const Eigen::Vector3d a (json::asNumber (poly[k - 1].at (0)), json::asNumber (poly[k - 1].at (1)),
                               json::asNumber (poly[k - 1].at (2)));
      const Eigen::Vector3d b (json::asNumber (poly[k].at (0)), json::asNumber (poly[k].at (1)),
                               json::asNumber (poly[k].at (2)));
      length += (b - a).norm ();
    }
    EXPECT_NEAR (json::asNumber (edge.at ("length")), length, 1e-3 * length + 1e-6);
    EXPECT_TRUE (edge.at ("curvature").is_number ());
  }
  for (std::size_t n = 0; n < nodes.size (); ++n) {
    EXPECT_EQ (json::asInt (nodes[n].at ("degree")), ends[n]);
    EXPECT_EQ (nodes[n].at ("position").size (), 3u);
  }

  // creases.pcd: kinds and edge ids consistent with the graph.
  EXPECT_EQ (fieldNames (out + "/creases.pcd"), (std::vector<std::string>{"x", "y", "z", "kind", "edge"}));
  pcl::PointCloud<CreasePoint> creases;
  ASSERT_EQ (pcl::io::loadPCDFile (out + "/creases.pcd", creases), 0);
  ASSERT_FALSE (creases.empty ());
  for (const auto& c : creases) {
    EXPECT_TRUE (c.kind == 1 || c.kind == -1);
    EXPECT_GE (c.edge, -1);
    EXPECT_LT (c.edge, static_cast<int> (edges.size ()));
  }

  // graph.ply: a PLY header whose counts match the body.
  const std::string ply = readAll (out + "/graph.ply");
  std::istringstream ss (ply);
  std::string line;
  std::getline (ss, line);
  EXPECT_EQ (line, "ply");
  std::size_t vertices = 0, segments = 0;
  while (std::getline (ss, line) && line != "end_header") {
    std::istringstream ls (line);
    std::string key, name;
    std::size_t count = 0;
    ls >> key >> name >> count;
    if (key == "element" && name == "vertex")
      vertices = count;
    if (key == "element" && name == "edge")
      segments = count;
  }
  std::size_t rows = 0;
  while (std::getline (ss, line))
    rows += !line.empty ();
  EXPECT_GT (vertices, 0u);
  EXPECT_GT (segments, 0u);
  EXPECT_EQ (rows, vertices + segments);
}

TEST (FeaturesTool, RejectsBadInputWithoutOutput)
{
  ScratchDir dir ("features");
  const RunResult r =
      runTool ("pcl_subsym_features", quote (dir.file ("missing.ply")) + " -o " + quote (dir.file ("out")));
  EXPECT_EQ (r.exit_code, 2);
  EXPECT_EQ (r.err.rfind ("error: " + dir.file ("missing.ply") + ": no such file", 0), 0u) << r.err;
  EXPECT_FALSE (std::filesystem::exists (dir.file ("out")));
  const RunResult h = runTool ("pcl_subsym_features", "--help");
  EXPECT_EQ (h.exit_code, 0);
  EXPECT_NE (h.out.find ("curvature.pcd"), std::string::npos);
}
