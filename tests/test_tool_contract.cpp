/*
 * The tools' contract: bad input → one `error: FILE: problem` line, exit 2,
 * no partial output; --config / --print-config; labels map back to input order.
 */
#include <gtest/gtest.h>

#include "tool_runner.h"

#include <pcl_subsym/io/json_util.h>
#include <pcl_subsym/point_types.h>

#include <nlohmann/json.hpp>

#include <pcl/io/pcd_io.h>

#include <cmath>
#include <filesystem>
#include <fstream>

using namespace pcl_subsym;
using namespace pcl_subsym::test;

namespace
{
pcl::PointCloud<pcl::PointXYZ>
bumpySheet (int n)
{
  pcl::PointCloud<pcl::PointXYZ> out;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      out.push_back (pcl::PointXYZ (i * 0.1f, j * 0.1f, 0.2f * std::sin (0.4f * i) * std::cos (0.3f * j)));
  return out;
}

/** Expect: exit 2, exactly one stderr line `error: <file>: …<needle>…`, nothing in outdir. */
void
expectInputError (const RunResult& r, const std::string& file, const std::string& needle, const ScratchDir& dir,
                  std::size_t entries_before)
{
  EXPECT_EQ (r.exit_code, 2) << r.err;
  EXPECT_EQ (r.err.rfind ("error: " + file + ": ", 0), 0u) << r.err;
  EXPECT_NE (r.err.find (needle), std::string::npos) << r.err;
  EXPECT_EQ (std::count (r.err.begin (), r.err.end (), '\n'), 1) << r.err;
  EXPECT_EQ (dir.count (), entries_before) << "partial output left behind";
}
} // namespace

TEST (ToolContract, DetectRejectsBadInputCleanly)
{
  ScratchDir dir ("contract");
  const std::string out = dir.file ("out");
  auto detect = [&] (const std::string& input) {
    return runTool ("pcl_subsym_detect", quote (input) + " -o " + quote (out));
  };

  std::ofstream (dir.file ("cloud.xyzzy")) << "1 2 3\n";
  std::ofstream (dir.file ("garbage.pcd")) << "garbage\n";
  pcl::io::savePCDFileBinary (dir.file ("full.pcd"), bumpySheet (30));
  const std::string data = readAll (dir.file ("full.pcd"));
  std::ofstream (dir.file ("cut.pcd"), std::ios::binary) << data.substr (0, data.size () - 100);
  std::filesystem::remove (dir.file ("full.pcd"));
  pcl::io::savePCDFileASCII (dir.file ("empty.pcd"), pcl::PointCloud<pcl::PointXYZ> ());
  pcl::PointCloud<pcl::PointXYZ> one, line, same;
  one.push_back (pcl::PointXYZ (1, 2, 3));
  for (int i = 0; i < 50; ++i) {
    line.push_back (pcl::PointXYZ (i, 2.0f * i, 0));
    same.push_back (pcl::PointXYZ (1, 1, 1));
  }
  pcl::io::savePCDFileASCII (dir.file ("one.pcd"), one);
  pcl::io::savePCDFileASCII (dir.file ("line.pcd"), line);
  pcl::io::savePCDFileASCII (dir.file ("same.pcd"), same);
  const std::size_t n = dir.count ();

  expectInputError (detect (dir.file ("missing.pcd")), dir.file ("missing.pcd"), "no such file", dir, n);
  expectInputError (detect (dir.file ("cloud.xyzzy")), dir.file ("cloud.xyzzy"), "unknown file extension", dir, n);
  expectInputError (detect (dir.file ("garbage.pcd")), dir.file ("garbage.pcd"), "PCD", dir, n);
  expectInputError (detect (dir.file ("cut.pcd")), dir.file ("cut.pcd"), "truncated", dir, n);
  expectInputError (detect (dir.file ("empty.pcd")), dir.file ("empty.pcd"), "empty", dir, n);
  expectInputError (detect (dir.file ("one.pcd")), dir.file ("one.pcd"), "only 1 finite point", dir, n);
  expectInputError (detect (dir.file ("line.pcd")), dir.file ("line.pcd"), "one line", dir, n);
  expectInputError (detect (dir.file ("same.pcd")), dir.file ("same.pcd"), "coincide", dir, n);
}

TEST (ToolContract, BadUsageAndConfigAreExit2)
{
  ScratchDir dir ("contract");
  pcl::io::savePCDFileBinary (dir.file ("in.pcd"), bumpySheet (30));
  std::ofstream (dir.file ("unknown.json")) << R"({"curvature": {"radius_spacin": 5}})";
  std::ofstream (dir.file ("range.json")) << R"({"curvature": {"radius_spacing": -1}})";
  std::ofstream (dir.file ("group.json")) << R"({"curvatur": {}})";
  std::ofstream (dir.file ("type.json")) << R"({"normals": {"k": 2.5}})";
  std::ofstream (dir.file ("syntax.json")) << "{\"normals\": {\"k\": 8,}}";
  const std::size_t n = dir.count ();
  const std::string base = quote (dir.file ("in.pcd")) + " -o " + quote (dir.file ("out"));

  RunResult r = runTool ("pcl_subsym_detect", base + " --config " + quote (dir.file ("unknown.json")));
  expectInputError (r, dir.file ("unknown.json"), "unknown parameter 'curvature.radius_spacin'", dir, n);
  r = runTool ("pcl_subsym_detect", base + " --config " + quote (dir.file ("range.json")));
  expectInputError (r, dir.file ("range.json"), "curvature.radius_spacing: value -1 is out of range", dir, n);
  r = runTool ("pcl_subsym_detect", base + " --config " + quote (dir.file ("group.json")));
  expectInputError (r, dir.file ("group.json"), "unknown parameter group 'curvatur'", dir, n);
  r = runTool ("pcl_subsym_detect", base + " --config " + quote (dir.file ("type.json")));
  expectInputError (r, dir.file ("type.json"), "normals.k: expected an integer", dir, n);
  r = runTool ("pcl_subsym_detect", base + " --config " + quote (dir.file ("syntax.json")));
  expectInputError (r, dir.file ("syntax.json"), "line 1, column", dir, n);
  r = runTool ("pcl_subsym_detect", base + " --config " + quote (dir.file ("none.json")));
  expectInputError (r, dir.file ("none.json"), "cannot open", dir, n);

  r = runTool ("pcl_subsym_detect", base + " --frobnicate");
  EXPECT_EQ (r.exit_code, 2);
  EXPECT_NE (r.err.find ("error: unknown option '--frobnicate'"), std::string::npos) << r.err;
  r = runTool ("pcl_subsym_detect", quote (dir.file ("in.pcd")));
  EXPECT_EQ (r.exit_code, 2);
  EXPECT_NE (r.err.find ("error: missing -o"), std::string::npos) << r.err;
  EXPECT_EQ (dir.count (), n);

  r = runTool ("pcl_subsym_detect", "--help");
  EXPECT_EQ (r.exit_code, 0);
  EXPECT_NE (r.out.find ("--config"), std::string::npos);
}

TEST (ToolContract, PrintConfigShowsOverridesInForce)
{
  ScratchDir dir ("contract");
  std::ofstream (dir.file ("c.json")) << R"({"curvature": {"radius_spacing": 5.5}, "general": {"seed": 7}})";
  const RunResult r = runTool ("pcl_subsym_detect", "--config " + quote (dir.file ("c.json")) + " --print-config");
  ASSERT_EQ (r.exit_code, 0) << r.err;
  const nlohmann::ordered_json v = json::parse (r.out);
  EXPECT_EQ (json::asNumber (v.at ("curvature").at ("radius_spacing")), 5.5);
  EXPECT_EQ (json::asInt (v.at ("general").at ("seed")), 7);
  EXPECT_EQ (json::asInt (v.at ("normals").at ("k")), 16); // untouched default
}

TEST (ToolContract, LabelsKeepInputCountAndOrderDespiteNaN)
{
  ScratchDir dir ("contract");
  auto cloud = bumpySheet (30);
  for (std::size_t i = 3; i < cloud.size (); i += 11)
    cloud[i].z = std::numeric_limits<float>::quiet_NaN ();
  cloud.is_dense = false;
  pcl::io::savePCDFileBinary (dir.file ("in.pcd"), cloud);
  const RunResult r = runTool ("pcl_subsym_detect", quote (dir.file ("in.pcd")) + " -o " + quote (dir.file ("out")));
  ASSERT_EQ (r.exit_code, 0) << r.err;
  EXPECT_NE (r.err.find ("warning: " + dir.file ("in.pcd") + ": dropped 82 of 900 points"), std::string::npos) << r.err;

  pcl::PointCloud<PointInstanceLabel> labels;
  ASSERT_EQ (pcl::io::loadPCDFile (dir.file ("out/labels.pcd"), labels), 0);
  ASSERT_EQ (labels.size (), cloud.size ());
  for (std::size_t i = 0; i < cloud.size (); ++i) {
    if (std::isfinite (cloud[i].z)) {
      EXPECT_EQ (labels[i].x, cloud[i].x);
      EXPECT_EQ (labels[i].z, cloud[i].z);
    }
    EXPECT_EQ (labels[i].group, -1);
  }
  const nlohmann::ordered_json report = json::parseFile (dir.file ("out/report.json"));
  EXPECT_EQ (json::asInt (report.at ("num_points")), 900);
  EXPECT_TRUE (report.at ("groups").is_array ());
  EXPECT_TRUE (report.at ("timings_s").at ("total").is_number ());
  EXPECT_TRUE (std::filesystem::exists (dir.file ("out/labels.ply")));
}
