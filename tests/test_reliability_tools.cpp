/*
 * The tools on inputs a LiDAR user brings: a georeferenced LAS file (labels written back
 * with its fields kept), and points that sample no surface (nothing found, quickly).
 */
#include <gtest/gtest.h>

#include "scene_fixtures.h"
#include "tool_runner.h"

#include <pcl_subsym/io/cloud_io.h>
#include <pcl_subsym/io/json_util.h>
#include <pcl_subsym/io/las_io.h>
#include <pcl_subsym/point_types.h>
#include <pcl_subsym/synth/scenes.h>

#include <nlohmann/json.hpp>

#include <pcl/io/pcd_io.h>

#include <cstring>
#include <random>

using namespace pcl_subsym;
using pcl_subsym::test::quote;
using pcl_subsym::test::runTool;
using pcl_subsym::test::ScratchDir;

namespace
{
/** A blob of double x y z at an offset, with intensity, classification, return number
  * and GPS time that follow the row (so we can tell rows apart after the round trip). */
pcl::PCLPointCloud2
lasBlob (const pcl::PointCloud<pcl::PointNormal>& cloud, const Eigen::Vector3d& offset)
{
  pcl::PCLPointCloud2 blob;
  const std::pair<const char*, std::uint8_t> fields[] = {{"x", pcl::PCLPointField::FLOAT64},
                                                         {"y", pcl::PCLPointField::FLOAT64},
                                                         {"z", pcl::PCLPointField::FLOAT64},
                                                         {"intensity", pcl::PCLPointField::UINT16},
                                                         {"classification", pcl::PCLPointField::UINT8},
                                                         {"return_number", pcl::PCLPointField::UINT8},
                                                         {"gps_time", pcl::PCLPointField::FLOAT64}};
  std::uint32_t offset_bytes = 0;
  for (const auto& f : fields) {
    pcl::PCLPointField field;
    field.name = f.first;
    field.datatype = f.second;
    field.count = 1;
    field.offset = offset_bytes;
    offset_bytes += static_cast<std::uint32_t> (pcl::getFieldSize (f.second));
    blob.fields.push_back (field);
  }
  blob.point_step = offset_bytes;
  blob.width = static_cast<std::uint32_t> (cloud.size ());
  blob.height = 1;
  blob.row_step = blob.point_step * blob.width;
  blob.data.resize (blob.row_step);
  for (std::size_t i = 0; i < cloud.size (); ++i) {
    std::uint8_t* row = blob.data.data () + i * blob.point_step;
    const double xyz[3] = {cloud[i].x + offset.x (), cloud[i].y + offset.y (), cloud[i].z + offset.z ()};
    std::memcpy (row, xyz, 24);
    const std::uint16_t intensity = static_cast<std::uint16_t> (i % 65536);
    const std::uint8_t classification = static_cast<std::uint8_t> (i % 19), ret = static_cast<std::uint8_t> (1 + i % 3);
    const double gps = 1000.0 + 0.001 * static_cast<double> (i);
    std::memcpy (row + 24, &intensity, 2);
    std::memcpy (row + 26, &classification, 1);
    std::memcpy (row + 27, &ret, 1);
    std::memcpy (row + 28, &gps, 8);
  }
  return blob;
}
} // namespace

TEST (LasDetect, GeoreferencedLasGivesLabelsLasWithItsFieldsKept)
{
  ScratchDir dir ("las_detect");
  const auto scene = pcl_subsym::test::makeScene ("facade", 100000);
  const Eigen::Vector3d offset (512345.0, 4012345.0, 120.0);
  writeLas (dir.file ("facade.las"), lasBlob (scene.cloud, offset), 1, 2);
  const auto r = runTool ("pcl_subsym_detect", quote (dir.file ("facade.las")) + " -o " + quote (dir.file ("out")));
  ASSERT_EQ (r.exit_code, 0) << r.err;
  EXPECT_NE (r.out.find ("labels.las"), std::string::npos) << r.out;
  const nlohmann::ordered_json report = json::parseFile (dir.file ("out/report.json"));
  ASSERT_GT (report.at ("groups").size (), 0u);

  pcl::PointCloud<PointInstanceLabel> labels;
  ASSERT_EQ (pcl::io::loadPCDFile (dir.file ("out/labels.pcd"), labels), 0);
  ASSERT_EQ (labels.size (), scene.cloud.size ());
  const pcl::PCLPointCloud2 back = readLas (dir.file ("out/labels.las"));
  ASSERT_EQ (back.width, scene.cloud.size ());
  for (const char* name : {"x", "intensity", "classification", "return_number", "gps_time", "label", "group", "u"})
    ASSERT_NE (blobField (back, name), nullptr) << name;
  std::size_t labelled = 0;
  for (std::size_t i = 0; i < labels.size (); i += 7) {
    // The input's records, in the input's order, with their fields.
    ASSERT_NEAR (blobFieldValue (back, *blobField (back, "x"), i), scene.cloud[i].x + offset.x (), 1e-3) << i;
    ASSERT_NEAR (blobFieldValue (back, *blobField (back, "y"), i), scene.cloud[i].y + offset.y (), 1e-3) << i;
    ASSERT_EQ (blobFieldValue (back, *blobField (back, "intensity"), i), static_cast<double> (i % 65536));
    ASSERT_EQ (blobFieldValue (back, *blobField (back, "classification"), i), static_cast<double> (i % 19));
    ASSERT_EQ (blobFieldValue (back, *blobField (back, "return_number"), i), static_cast<double> (1 + i % 3));
    ASSERT_NEAR (blobFieldValue (back, *blobField (back, "gps_time"), i), 1000.0 + 0.001 * i, 1e-9);
    // The labels of labels.pcd, row for row.
    ASSERT_EQ (blobFieldValue (back, *blobField (back, "label"), i), labels[i].label) << i;
    ASSERT_EQ (blobFieldValue (back, *blobField (back, "group"), i), labels[i].group) << i;
    labelled += labels[i].label != 0;
  }
  EXPECT_GT (labelled, 1000u);
  // labels.pcd is in the file's frame too.
  EXPECT_NEAR (labels[0].x, scene.cloud[0].x + offset.x (), 0.1);

  // A later run of a PCD input into the same OUTDIR leaves no stale labels.las behind.
  ASSERT_EQ (pcl::io::savePCDFileBinary (dir.file ("facade.pcd"), scene.cloud), 0);
  const auto again = runTool ("pcl_subsym_detect", quote (dir.file ("facade.pcd")) + " -o " + quote (dir.file ("out")));
  ASSERT_EQ (again.exit_code, 0) << again.err;
  EXPECT_FALSE (std::filesystem::exists (dir.file ("out/labels.las")));
}

TEST (LasDetect, LazIsRefusedWithAHint)
{
  ScratchDir dir ("las_detect");
  std::ofstream (dir.file ("scan.laz")) << "LASF";
  const auto r = runTool ("pcl_subsym_detect", quote (dir.file ("scan.laz")) + " -o " + quote (dir.file ("out")));
  EXPECT_EQ (r.exit_code, 2);
  EXPECT_NE (r.err.find ("laszip"), std::string::npos) << r.err;
  EXPECT_FALSE (std::filesystem::exists (dir.file ("out/report.json")));
}

TEST (NoSurface, PointsFillingAVolumeGiveNothingFoundWithoutTheStages)
{
  ScratchDir dir ("no_surface");
  pcl::PointCloud<pcl::PointXYZ> cube;
  std::mt19937 rng (1);
  std::uniform_real_distribution<float> u (0.0f, 1.0f);
  for (int i = 0; i < 20000; ++i)
    cube.push_back (pcl::PointXYZ (u (rng), u (rng), u (rng)));
  ASSERT_EQ (pcl::io::savePCDFileBinary (dir.file ("cube.pcd"), cube), 0);
  const auto r = runTool ("pcl_subsym_detect", quote (dir.file ("cube.pcd")) + " -o " + quote (dir.file ("out")));
  ASSERT_EQ (r.exit_code, 0) << r.err;
  EXPECT_NE (r.out.find ("fill a volume"), std::string::npos) << r.out;
  const nlohmann::ordered_json report = json::parseFile (dir.file ("out/report.json"));
  EXPECT_EQ (report.at ("groups").size (), 0u);
  EXPECT_GT (json::asNumber (report.at ("surface_variation")), 0.22);
  EXPECT_FALSE (report.at ("timings_s").contains ("curvature")) << "the stages ran";
  pcl::PointCloud<PointInstanceLabel> labels;
  ASSERT_EQ (pcl::io::loadPCDFile (dir.file ("out/labels.pcd"), labels), 0);
  ASSERT_EQ (labels.size (), cube.size ());
  for (const auto& p : labels)
    ASSERT_EQ (p.label, 0u);

  // A surface (the facade) measures far below the limit and runs the stages.
  ASSERT_EQ (
      pcl::io::savePCDFileBinary (dir.file ("facade.pcd"), pcl_subsym::test::makeScene ("facade", 60000, 0.005).cloud),
      0);
  const auto f = runTool ("pcl_subsym_detect", quote (dir.file ("facade.pcd")) + " -o " + quote (dir.file ("facade")));
  ASSERT_EQ (f.exit_code, 0) << f.err;
  const nlohmann::ordered_json fr = json::parseFile (dir.file ("facade/report.json"));
  EXPECT_LT (json::asNumber (fr.at ("surface_variation")), 0.15);
  EXPECT_TRUE (fr.at ("timings_s").contains ("curvature"));
}
