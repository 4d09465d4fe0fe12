/*
 * Attribute transfer (§5): AttributeTransfer on hand-built labels with exact answers
 * (nearest, inverse-distance mean, weighted vote, the distance limit, rows that keep
 * their values, bad input), and pcl_subsym_transfer as a user runs it: a pattern
 * painted on one window of a generated facade as a function of its true template
 * coordinates must reappear on the other windows at their own template coordinates;
 * bad input is exit 2 without an output file.
 */
#include <gtest/gtest.h>

#include "tool_runner.h"

#include <pcl_subsym/apps/attribute_transfer.h>
#include <pcl_subsym/io/cloud_io.h>
#include <pcl_subsym/io/json_util.h>
#include <pcl_subsym/point_types.h>
#include <pcl_subsym/synth/scenes.h>

#include <nlohmann/json.hpp>

#include <pcl/PCLPointCloud2.h>
#include <pcl/common/io.h>
#include <pcl/conversions.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <set>

using namespace pcl_subsym;
using namespace pcl_subsym::test;

namespace
{

const float kNaN = std::numeric_limits<float>::quiet_NaN ();

PointInstanceLabel
labelRow (float x, float y, float z, std::uint32_t label, int group, float u, float v, float w)
{
  PointInstanceLabel p;
  p.x = x;
  p.y = y;
  p.z = z;
  p.label = label;
  p.group = group;
  p.u = u;
  p.v = v;
  p.w = w;
  return p;
}

/** The source's value at grid point (i, j). */
float
gridValue (int i, int j)
{
  return 10.0f * i + j;
}

/** Hand-built labels: group 0 = instance 1 (the reference, a 5 × 5 unit grid in the
  * plane z = 0, its u v w its own positions) and instance 2 (a copy 10 units to the
  * right whose point (i, j) corresponds to the reference position (i + 0.25, j, 0)),
  * plus a point of instance 2 whose u v w is far off (100, 0, 0), one with a NaN u v w,
  * background rows (label 0) and group 1 (instances 3 and 4, which share the first
  * group's u v w values and must not be touched). Rows: 25 source, 25 target, 2 odd
  * targets, 3 background, 2 × 4 of group 1. */
pcl::PointCloud<PointInstanceLabel>::Ptr
handBuiltLabels ()
{
  pcl::PointCloud<PointInstanceLabel>::Ptr c (new pcl::PointCloud<PointInstanceLabel>);
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j)
      c->push_back (labelRow (i, j, 0, 1, 0, i, j, 0));
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j)
      c->push_back (labelRow (10 + i, j, 0, 2, 0, i + 0.25f, j, 0));
  c->push_back (labelRow (20, 0, 0, 2, 0, 100, 0, 0));
  c->push_back (labelRow (21, 0, 0, 2, 0, kNaN, kNaN, kNaN));
  for (int b = 0; b < 3; ++b)
    c->push_back (labelRow (-5, b, 0, 0, -1, kNaN, kNaN, kNaN));
  for (std::uint32_t l = 3; l <= 4; ++l)
    for (int i = 0; i < 4; ++i)
      c->push_back (labelRow (30 + i, l, 0, l, 1, i, 0, 0));
  c->width = static_cast<std::uint32_t> (c->size ());
  c->height = 1;
  return c;
}

/** Values for handBuiltLabels: gridValue on the source, -1 - row on every other row;
  * column 1 is column 0 doubled (two channels). */
Eigen::MatrixXf
handBuiltValues (const pcl::PointCloud<PointInstanceLabel>& labels)
{
  Eigen::MatrixXf v (labels.size (), 2);
  for (std::size_t r = 0; r < labels.size (); ++r) {
    const bool source = labels[r].label == 1;
    v (r, 0) = source ? gridValue (static_cast<int> (labels[r].x), static_cast<int> (labels[r].y))
                      : -1.0f - static_cast<float> (r);
    v (r, 1) = 2.0f * v (r, 0);
  }
  return v;
}

constexpr std::size_t kTargetRow = 25; // first row of instance 2
constexpr std::size_t kFarRow = 50;    // instance 2, u v w far off
constexpr std::size_t kNanRow = 51;    // instance 2, u v w NaN

} // namespace

TEST (AttributeTransfer, NearestAndInverseDistanceMeanOnAHandBuiltGroup)
{
  const auto labels = handBuiltLabels ();
  const Eigen::MatrixXf values = handBuiltValues (*labels);
  AttributeTransfer t;
  t.setLabels (labels);
  t.setSourceLabel (1);
  Eigen::MatrixXf out;
  ASSERT_TRUE (t.transfer (values, out));
  ASSERT_EQ (out.rows (), values.rows ());
  ASSERT_EQ (out.cols (), 2);
  // k = 1: target (i, j) looks up (i + 0.25, j): the nearest source point is (i, j).
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j) {
      const std::size_t r = kTargetRow + 5 * i + j;
      EXPECT_EQ (out (r, 0), gridValue (i, j)) << i << " " << j;
      EXPECT_EQ (out (r, 1), 2.0f * gridValue (i, j));
    }
  // No distance limit: the far point takes the nearest source value, (4, 0).
  EXPECT_EQ (out (kFarRow, 0), gridValue (4, 0));
  // Every other row keeps its value: the source, the NaN u v w, background, group 1.
  for (std::size_t r = 0; r < labels->size (); ++r)
    if ((*labels)[r].label != 2 || r == kNanRow)
      EXPECT_EQ (out.row (r), values.row (r)) << "row " << r;
  AttributeTransferResult res = t.getResult ();
  EXPECT_EQ (res.group, 0);
  EXPECT_EQ (res.source_points, 25u);
  EXPECT_EQ (res.target_instances, 1u);
  EXPECT_EQ (res.target_points, 26u);
  EXPECT_EQ (res.changed, 26u);
  EXPECT_EQ (res.beyond_max_distance, 0u);

  // k = 2: the two nearest are (i, j) at 0.25 and (i + 1, j) at 0.75, weights 4 and 4/3:
  // (3 v(i, j) + v(i + 1, j)) / 4 = v(i, j) + 2.5. (At i = 4 the second is (4, j ± 1).)
  t.setNeighbours (2);
  t.setMaxDistance (1.0);
  ASSERT_TRUE (t.transfer (values, out));
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 5; ++j) {
      const std::size_t r = kTargetRow + 5 * i + j;
      EXPECT_NEAR (out (r, 0), gridValue (i, j) + 2.5f, 1e-4f) << i << " " << j;
      EXPECT_NEAR (out (r, 1), 2.0f * (gridValue (i, j) + 2.5f), 2e-4f);
    }
  // With the limit 1, (4, j ± 1) at 1.03 does not count: (4, j) alone.
  for (int j = 0; j < 5; ++j)
    EXPECT_EQ (out (kTargetRow + 20 + j, 0), gridValue (4, j));
  // The far point has no source within 1: it keeps its value.
  EXPECT_EQ (out (kFarRow, 0), values (kFarRow, 0));
  res = t.getResult ();
  EXPECT_EQ (res.changed, 25u);
  EXPECT_EQ (res.beyond_max_distance, 1u);

  // The same output on one thread and on several.
  Eigen::MatrixXf one;
  t.setNumberOfThreads (1);
  ASSERT_TRUE (t.transfer (values, one));
  t.setNumberOfThreads (3);
  ASSERT_TRUE (t.transfer (values, out));
  EXPECT_EQ (one, out);
}

TEST (AttributeTransfer, ScalingAndPermutingTheRowsChangeNothing)
{
  // Millimetres instead of metres (positions, u v w and the distance limit × 1000), and
  // the rows in reverse order: the same values on the same points.
  const auto labels = handBuiltLabels ();
  const Eigen::MatrixXf values = handBuiltValues (*labels);
  AttributeTransfer t;
  t.setLabels (labels);
  t.setSourceLabel (1);
  t.setNeighbours (3);
  t.setMaxDistance (1.0);
  Eigen::MatrixXf base;
  ASSERT_TRUE (t.transfer (values, base));

  pcl::PointCloud<PointInstanceLabel>::Ptr copy (new pcl::PointCloud<PointInstanceLabel>);
  const std::size_t n = labels->size ();
  Eigen::MatrixXf reversed (n, values.cols ());
  for (std::size_t r = 0; r < n; ++r) {
    PointInstanceLabel p = (*labels)[n - 1 - r];
    p.x *= 1000.0f;
    p.y *= 1000.0f;
    p.z *= 1000.0f;
    p.u *= 1000.0f;
    p.v *= 1000.0f;
    p.w *= 1000.0f;
    copy->push_back (p);
    reversed.row (r) = values.row (n - 1 - r);
  }
  t.setLabels (copy);
  t.setMaxDistance (1000.0);
  Eigen::MatrixXf out;
  ASSERT_TRUE (t.transfer (reversed, out));
  for (std::size_t r = 0; r < n; ++r)
    for (int c = 0; c < values.cols (); ++c)
      EXPECT_NEAR (out (n - 1 - r, c), base (r, c), 1e-4f * (1.0f + std::abs (base (r, c)))) << "row " << r;
}

TEST (AttributeTransfer, CoincidentSourcePointsTakeAllTheWeight)
{
  // A target whose u v w is exactly a source point's (d = 0) takes that point's value,
  // whatever k.
  const auto labels = handBuiltLabels ();
  (*labels)[kTargetRow].u = 2.0f; // target row 25 now corresponds to (2, 3)
  (*labels)[kTargetRow].v = 3.0f;
  const Eigen::MatrixXf values = handBuiltValues (*labels);
  AttributeTransfer t;
  t.setLabels (labels);
  t.setSourceLabel (1);
  t.setNeighbours (6);
  Eigen::MatrixXf out;
  ASSERT_TRUE (t.transfer (values, out));
  EXPECT_EQ (out (kTargetRow, 0), gridValue (2, 3));
}

TEST (AttributeTransfer, VoteKeepsCategoriesAndTheNearestWinsATie)
{
  // Source points on a line: x = 0 (class 7), x = 1.1 and 1.2 (class 9). A target looking
  // up x = 0.5 has them at 0.5, 0.6, 0.7 (weights 2, 1.67, 1.43): the nearest is class 7,
  // the vote of 3 is class 9 (3.1 > 2), the mean of 3 is a made-up 8.2.
  pcl::PointCloud<PointInstanceLabel>::Ptr labels (new pcl::PointCloud<PointInstanceLabel>);
  for (const float x : {0.0f, 1.1f, 1.2f})
    labels->push_back (labelRow (x, 0, 0, 5, 2, x, 0, 0));
  labels->push_back (labelRow (9, 0, 0, 6, 2, 0.5f, 0, 0));
  // A second target at x = 0.6: 7 at 0.6, 9 at 0.5 and 0.6: with k = 2 the tie between 7 (w
  // 1/0.6) and 9 (1/0.5) goes to 9, the nearer one's row.
  labels->push_back (labelRow (9, 1, 0, 6, 2, 0.6f, 0, 0));
  Eigen::MatrixXf values (5, 1);
  values << 7, 9, 9, 0, 0;
  AttributeTransfer t;
  t.setLabels (labels);
  t.setSourceLabel (5);
  Eigen::MatrixXf out;
  t.setAverage (false);
  ASSERT_TRUE (t.transfer (values, out));
  EXPECT_EQ (out (3, 0), 7.0f); // k = 1: the nearest
  t.setNeighbours (3);
  ASSERT_TRUE (t.transfer (values, out));
  EXPECT_EQ (out (3, 0), 9.0f);
  t.setNeighbours (2);
  ASSERT_TRUE (t.transfer (values, out));
  EXPECT_EQ (out (4, 0), 9.0f);
  t.setNeighbours (3);
  t.setAverage (true);
  ASSERT_TRUE (t.transfer (values, out));
  const double w0 = 1 / 0.5, w1 = 1 / 0.6, w2 = 1 / 0.7;
  EXPECT_NEAR (out (3, 0), (7 * w0 + 9 * w1 + 9 * w2) / (w0 + w1 + w2), 1e-4);
  // More neighbours than source points: all of them.
  t.setNeighbours (50);
  ASSERT_TRUE (t.transfer (values, out));
  EXPECT_NEAR (out (3, 0), (7 * w0 + 9 * w1 + 9 * w2) / (w0 + w1 + w2), 1e-4);
}

TEST (AttributeTransfer, SourceRowsWithoutFiniteValuesAreLeftOut)
{
  const auto labels = handBuiltLabels ();
  Eigen::MatrixXf values = handBuiltValues (*labels);
  values (0, 1) = kNaN; // source (0, 0) leaves the lookup: target (0, 0) takes (1, 0)
  AttributeTransfer t;
  t.setLabels (labels);
  t.setSourceLabel (1);
  Eigen::MatrixXf out;
  ASSERT_TRUE (t.transfer (values, out));
  EXPECT_EQ (t.getResult ().source_points, 24u);
  EXPECT_TRUE (std::isnan (out (0, 1))); // the source row keeps its own (NaN) value
  EXPECT_TRUE (out.row (kTargetRow).allFinite ());
  EXPECT_EQ (out (kTargetRow, 0), gridValue (1, 0)); // (0.25, 0): (1, 0) at 0.75, (0, 1) at 1.03
}

TEST (AttributeTransfer, FailsCleanlyOnBadInput)
{
  const auto labels = handBuiltLabels ();
  const Eigen::MatrixXf values = handBuiltValues (*labels);
  Eigen::MatrixXf out = Eigen::MatrixXf::Ones (3, 3);
  AttributeTransfer t;
  t.setSourceLabel (1);
  EXPECT_FALSE (t.transfer (values, out)); // no labels
  EXPECT_EQ (out.size (), 0);
  t.setLabels (labels);
  EXPECT_FALSE (t.transfer (values.topRows (10), out));                  // size mismatch
  EXPECT_FALSE (t.transfer (Eigen::MatrixXf (labels->size (), 0), out)); // no channel
  t.setSourceLabel (0);
  EXPECT_FALSE (t.transfer (values, out)); // label 0
  t.setSourceLabel (99);
  EXPECT_FALSE (t.transfer (values, out)); // absent
  const auto ungrouped = handBuiltLabels ();
  for (auto& p : *ungrouped)
    if (p.label == 1)
      p.group = -1;
  t.setLabels (ungrouped);
  t.setSourceLabel (1);
  EXPECT_FALSE (t.transfer (values, out)); // in no group
  t.setLabels (labels);
  t.setNeighbours (0);
  EXPECT_FALSE (t.transfer (values, out));
  t.setNeighbours (1);
  t.setMaxDistance (-1.0);
  EXPECT_FALSE (t.transfer (values, out));
  t.setMaxDistance (0.0);
  Eigen::MatrixXf nan_source = values;
  for (int r = 0; r < 25; ++r)
    nan_source (r, 0) = kNaN;
  EXPECT_FALSE (t.transfer (nan_source, out)); // no source row with finite values
  EXPECT_EQ (out.size (), 0);
  EXPECT_TRUE (t.transfer (values, out));
}

// ---------------------------------------------------------------- the tool

namespace
{

/** A colour packed as PCL's rgb float. */
float
packRgb (std::uint8_t r, std::uint8_t g, std::uint8_t b)
{
  const std::uint32_t packed = (std::uint32_t (r) << 16) | (std::uint32_t (g) << 8) | b;
  float f;
  std::memcpy (&f, &packed, 4);
  return f;
}

/** The checkerboard painted on the source window: cells 0.2 wide in tu and tv, offset by
  * half a cell so that the reveals (tu = ±½, tv = 0) lie mid-cell, not on an edge. */
int
checker (float tu, float tv)
{
  return (static_cast<int> (std::floor ((tu + 0.6f) / 0.2f)) + static_cast<int> (std::floor ((tv + 0.1f) / 0.2f))) & 1;
}

/** A smooth pattern of the template coordinates. */
float
smooth (float tu, float tv, float tw)
{
  return tu + 0.5f * tv + 0.25f * tw;
}

/** One input row of the painted facade: x y z, the scene's normals (so that loading
  * does not estimate them), rgb (checker red / blue, grey off the
  * source), intensity (checker 2 / 1, 0 off the source), smooth (the smooth pattern,
  * 0 off the source). */
struct EIGEN_ALIGN16 PaintedPoint
{
  PCL_ADD_POINT4D;
  PCL_ADD_NORMAL4D;
  PCL_ADD_RGB;
  float intensity;
  float smooth;
  PCL_MAKE_ALIGNED_OPERATOR_NEW
};

} // namespace

POINT_CLOUD_REGISTER_POINT_STRUCT (PaintedPoint,
                                   (float, x, x) (float, y, y) (float, z, z) (float, normal_x,
                                                                              normal_x) (float, normal_y, normal_y) (
                                       float, normal_z, normal_z) (float, rgb, rgb) (float, intensity,
                                                                                     intensity) (float, smooth, smooth))

namespace
{

/** Agreement of one transfer at the targets (truth instance ≠ 0, detected in the
  * source's group, not the source). */
struct Agreement
{
  std::size_t targets = 0;
  double checker_correct = 0.0; // fraction with the checker cell of their own template coordinates
  double colour_correct = 0.0;  // the same through rgb
  double smooth_median = 0.0;   // median |error| of the smooth pattern / its range on the source (k = 1)
  double smooth_p90 = 0.0;
  double smooth_median_k = 0.0; // the same with the inverse-distance mean of k
  double smooth_p90_k = 0.0;
};

/** The field name of an output blob as one double per row. */
std::vector<double>
column (const pcl::PCLPointCloud2& blob, const std::string& name)
{
  const pcl::PCLPointField* f = blobField (blob, name);
  EXPECT_TRUE (f) << "no field " << name;
  std::vector<double> v;
  if (!f)
    return v;
  for (std::size_t i = 0; i < static_cast<std::size_t> (blob.width) * blob.height; ++i)
    v.push_back (blobFieldValue (blob, *f, i));
  return v;
}

double
quantile (std::vector<double> v, double q)
{
  if (v.empty ())
    return std::numeric_limits<double>::quiet_NaN ();
  const std::size_t k = std::min (v.size () - 1, static_cast<std::size_t> (q * v.size ()));
  std::nth_element (v.begin (), v.begin () + k, v.end ());
  return v[k];
}

/** A detected scene, painted and transferred: generate, detect (the tool), paint the
  * pattern on the window of the source label (reference = the group's reference,
  * else the first other complete instance), transfer rgb, intensity and smooth (k = 1)
  * and smooth again with k = smooth_k, measure at the targets. */
Agreement
paintAndTransfer (const std::string& scene_name, long long points, std::uint64_t seed, const std::string& sampling,
                  bool from_reference, int smooth_k = 4)
{
  ScratchDir dir ("transfer_" + scene_name);
  synth::SceneOptions o;
  o.scene = scene_name;
  o.num_points = points;
  o.seed = seed;
  o.sampling = sampling;
  const synth::Scene scene = synth::generateScene (o);
  EXPECT_EQ (pcl::io::savePCDFileBinary (dir.file ("scene.pcd"), scene.cloud), 0);
  const RunResult det =
      runTool ("pcl_subsym_detect", quote (dir.file ("scene.pcd")) + " -o " + quote (dir.file ("det")));
  EXPECT_EQ (det.exit_code, 0) << det.err;
  const nlohmann::ordered_json report = json::parseFile (dir.file ("det/report.json"));
  Agreement a;
  if (json::array (report.at ("groups")).empty ()) {
    ADD_FAILURE () << "no group detected";
    return a;
  }
  const nlohmann::ordered_json& g = json::array (report.at ("groups")).front ();
  const long long ref = json::asInt (g.at ("reference_instance"));
  std::uint32_t source = 0;
  for (const auto& inst : json::array (g.at ("instances"))) {
    const bool is_ref = json::asInt (inst.at ("id")) == ref;
    if (is_ref == from_reference && (is_ref || json::asBool (inst.at ("complete"))) && source == 0)
      source = static_cast<std::uint32_t> (json::asInt (inst.at ("label")));
  }
  EXPECT_NE (source, 0u);
  pcl::PointCloud<PointInstanceLabel> labels;
  EXPECT_EQ (pcl::io::loadPCDFile (dir.file ("det/labels.pcd"), labels), 0);
  EXPECT_EQ (labels.size (), scene.cloud.size ());
  const int group = static_cast<int> (json::asInt (g.at ("id")));

  // The source's window: the truth instance most of its rows are on.
  std::map<int, std::size_t> votes;
  for (std::size_t i = 0; i < labels.size (); ++i)
    if (labels[i].label == source && scene.truth[i].instance > 0)
      ++votes[scene.truth[i].instance];
  int window = 0;
  std::size_t most = 0;
  for (const auto& v : votes)
    if (v.second > most) {
      most = v.second;
      window = v.first;
    }
  pcl::PointCloud<PaintedPoint> painted;
  painted.resize (scene.cloud.size ());
  float lo = INFINITY, hi = -INFINITY;
  for (std::size_t i = 0; i < painted.size (); ++i) {
    PaintedPoint& p = painted[i];
    p.getVector3fMap () = scene.cloud[i].getVector3fMap ();
    p.getNormalVector3fMap () = scene.cloud[i].getNormalVector3fMap ();
    const auto& t = scene.truth[i];
    const bool on = t.instance == window;
    const int c = on ? checker (t.tu, t.tv) : 0;
    p.rgb = on ? (c ? packRgb (255, 0, 0) : packRgb (0, 0, 255)) : packRgb (128, 128, 128);
    p.intensity = on ? 1.0f + static_cast<float> (c) : 0.0f;
    p.smooth = on ? smooth (t.tu, t.tv, t.tw) : 0.0f;
    if (on) {
      lo = std::min (lo, p.smooth);
      hi = std::max (hi, p.smooth);
    }
  }
  painted.width = static_cast<std::uint32_t> (painted.size ());
  painted.height = 1;
  EXPECT_EQ (pcl::io::savePCDFileBinary (dir.file ("painted.pcd"), painted), 0);

  const std::string common =
      quote (dir.file ("painted.pcd")) + " --result " + quote (dir.file ("det")) + " --from " + std::to_string (source);
  const RunResult rgb = runTool ("pcl_subsym_transfer", common + " -o " + quote (dir.file ("rgb.ply")));
  EXPECT_EQ (rgb.exit_code, 0) << rgb.err;
  std::cout << "[ transfer ] " << rgb.out;
  const RunResult inten =
      runTool ("pcl_subsym_transfer", common + " --field intensity -o " + quote (dir.file ("intensity.ply")));
  EXPECT_EQ (inten.exit_code, 0) << inten.err;
  const RunResult sm =
      runTool ("pcl_subsym_transfer", common + " --field smooth -o " + quote (dir.file ("smooth.ply")));
  EXPECT_EQ (sm.exit_code, 0) << sm.err;
  const RunResult smk =
      runTool ("pcl_subsym_transfer", common + " --field smooth --neighbours " + std::to_string (smooth_k) + " -o " +
                                          quote (dir.file ("smooth_k.ply")));
  EXPECT_EQ (smk.exit_code, 0) << smk.err;

  pcl::PCLPointCloud2 rgb_out, int_out, sm_out, smk_out;
  EXPECT_EQ (pcl::io::loadPLYFile (dir.file ("rgb.ply"), rgb_out), 0);
  EXPECT_EQ (pcl::io::loadPLYFile (dir.file ("intensity.ply"), int_out), 0);
  EXPECT_EQ (pcl::io::loadPLYFile (dir.file ("smooth.ply"), sm_out), 0);
  EXPECT_EQ (pcl::io::loadPLYFile (dir.file ("smooth_k.ply"), smk_out), 0);
  // The PLY has red green blue properties (MeshLab's colours).
  EXPECT_NE (readAll (dir.file ("rgb.ply")).find ("property uchar red"), std::string::npos);
  const std::vector<double> intensity = column (int_out, "intensity"), smooth_v = column (sm_out, "smooth"),
                            smooth_k_v = column (smk_out, "smooth"), out_label = column (int_out, "label");
  const pcl::PCLPointField* rgb_field = blobField (rgb_out, "rgb");
  EXPECT_TRUE (rgb_field);
  // PCL_SUBSYM_TRANSFER_KEEP=DIR keeps the files (for pictures and timings).
  if (const char* keep = std::getenv ("PCL_SUBSYM_TRANSFER_KEEP")) {
    const std::filesystem::path to =
        std::filesystem::path (keep) /
        (scene_name + "_" + sampling + "_" + std::to_string (seed) + (from_reference ? "_ref" : ""));
    std::filesystem::create_directories (to);
    std::filesystem::copy (
        dir.path (), to, std::filesystem::copy_options::recursive | std::filesystem::copy_options::overwrite_existing);
  }
  if (intensity.size () != labels.size () || smooth_v.size () != labels.size () ||
      smooth_k_v.size () != labels.size () || !rgb_field)
    return a;
  std::size_t checker_ok = 0, colour_ok = 0;
  std::vector<double> err, err_k;
  for (std::size_t i = 0; i < labels.size (); ++i) {
    EXPECT_EQ (out_label[i], labels[i].label);
    const auto& t = scene.truth[i];
    const bool target = labels[i].group == group && labels[i].label != 0 && labels[i].label != source && t.instance > 0;
    if (!target) {
      // Rows outside the targets keep the input's values.
      if (labels[i].group != group)
        EXPECT_EQ (intensity[i], painted[i].intensity) << "row " << i;
      continue;
    }
    ++a.targets;
    const int c = checker (t.tu, t.tv);
    checker_ok += intensity[i] == 1 + c;
    float packed_f = static_cast<float> (blobFieldValue (rgb_out, *rgb_field, i));
    std::uint32_t packed;
    std::memcpy (&packed, &packed_f, 4);
    colour_ok += packed == (c ? 0xff0000u : 0x0000ffu);
    err.push_back (std::abs (smooth_v[i] - smooth (t.tu, t.tv, t.tw)) / (hi - lo));
    err_k.push_back (std::abs (smooth_k_v[i] - smooth (t.tu, t.tv, t.tw)) / (hi - lo));
  }
  if (a.targets == 0)
    return a;
  a.checker_correct = static_cast<double> (checker_ok) / a.targets;
  a.colour_correct = static_cast<double> (colour_ok) / a.targets;
  a.smooth_median = quantile (err, 0.5);
  a.smooth_p90 = quantile (err, 0.9);
  a.smooth_median_k = quantile (err_k, 0.5);
  a.smooth_p90_k = quantile (err_k, 0.9);
  std::cout << "[ transfer ] " << scene_name << " " << points << " " << sampling << " seed " << seed << ", from label "
            << source << (from_reference ? " (reference)" : "") << ": " << a.targets << " target points, checker "
            << a.checker_correct << " correct (rgb " << a.colour_correct << "), smooth pattern error median "
            << a.smooth_median << ", p90 " << a.smooth_p90 << " of its range (k = " << smooth_k << ": "
            << a.smooth_median_k << ", " << a.smooth_p90_k << ")" << std::endl;
  return a;
}

} // namespace

TEST (TransferTool, PatternOnOneWindowReappearsAtTheOthersTemplateCoordinates)
{
  // Random sampling (seed 1) from a non-reference window (two steps through the
  // reference's u v w), and grid sampling (seed 2) from the reference window.
  // Measured at this revision: 0.889 / 0.909 of the targets get the checker cell of
  // their own template coordinates (rgb the same); the smooth pattern's error is
  // median 0.74 % / 0.69 %, p90 1.9 % / 1.7 % of its range with the nearest source point,
  // and median 0.57 % / 0.42 %, p90 1.8 % / 1.6 % with the mean of 4 (measured
  // once more over seeds 1, 2 from either window: 0.86-0.89; the README's table). The limit is the correspondences, not
  // the lookup: a target's u v w is off its true correspondent by ~1 % of a window's
  // diagonal here (Detection.RandomlySampledFacadeAt100kOverSeeds), about 0.015 of a
  // window's width in template units, and a cell is 0.2 wide, so the targets within
  // that of a cell edge (a tenth of them) may land in the neighbouring cell; comparing
  // each target's u v w with the truth of the reference point there gives 0.90 on seed
  // 1, the transfer from the reference 0.887. A vote of 16 neighbours instead of the
  // nearest gains 0.7 points.
  for (const auto& c : {std::make_tuple (std::uint64_t (1), std::string ("random"), false),
                        std::make_tuple (std::uint64_t (2), std::string ("grid"), true)}) {
    SCOPED_TRACE (std::get<1> (c));
    const Agreement a = paintAndTransfer ("facade", 100000, std::get<0> (c), std::get<1> (c), std::get<2> (c));
    EXPECT_GT (a.targets, 20000u);
    EXPECT_GE (a.checker_correct, 0.86);
    EXPECT_EQ (a.colour_correct, a.checker_correct);
    EXPECT_LT (a.smooth_median, 0.01);
    EXPECT_LT (a.smooth_p90, 0.025);
    // Averaging 4 neighbours removes part of the nearest point's offset.
    EXPECT_LT (a.smooth_median_k, a.smooth_median);
    EXPECT_LT (a.smooth_median_k, 0.008);
  }
}

namespace
{

/** A small scene for the tool's contract: a 20 × 10 grid in the plane z = 0 with an
  * intensity field; the left half (x < 10) is instance 1, the right half instance 2,
  * whose point (x, y) corresponds to (x − 10, y): labels.pcd and a report.json in det/. */
void
writeSmallScene (const ScratchDir& dir)
{
  pcl::PointCloud<pcl::PointXYZI> in;
  pcl::PointCloud<PointInstanceLabel> labels;
  for (int x = 0; x < 20; ++x)
    for (int y = 0; y < 10; ++y) {
      pcl::PointXYZI p;
      p.x = static_cast<float> (x);
      p.y = static_cast<float> (y);
      p.z = 0.0f;
      p.intensity = x < 10 ? static_cast<float> (100 * x + y) : -1.0f;
      in.push_back (p);
      labels.push_back (x < 10 ? labelRow (x, y, 0, 1, 0, x, y, 0) : labelRow (x, y, 0, 2, 0, x - 10, y, 0));
    }
  // A background row in no instance, and a row of instance 3 in no group.
  for (const std::uint32_t l : {0u, 3u}) {
    pcl::PointXYZI p;
    p.x = -3.0f;
    p.y = static_cast<float> (l);
    p.z = 1.0f;
    p.intensity = 5.0f;
    in.push_back (p);
    labels.push_back (labelRow (p.x, p.y, p.z, l, -1, l ? p.x : kNaN, l ? p.y : kNaN, l ? p.z : kNaN));
  }
  ASSERT_EQ (pcl::io::savePCDFileBinary (dir.file ("in.pcd"), in), 0);
  std::filesystem::create_directories (dir.file ("det"));
  ASSERT_EQ (pcl::io::savePCDFileBinary (dir.file ("det/labels.pcd"), labels), 0);
  std::ofstream (dir.file ("det/report.json")) << "{\"groups\": []}\n";
  // The same cloud without intensity, and with one row fewer.
  pcl::PointCloud<pcl::PointXYZ> bare;
  pcl::copyPointCloud (in, bare);
  ASSERT_EQ (pcl::io::savePCDFileBinary (dir.file ("bare.pcd"), bare), 0);
  in.erase (in.end () - 1);
  ASSERT_EQ (pcl::io::savePCDFileBinary (dir.file ("short.pcd"), in), 0);
}

} // namespace

TEST (TransferTool, CopiesTheFieldExactlyOnASmallScene)
{
  ScratchDir dir ("transfer_small");
  writeSmallScene (dir);
  const RunResult r =
      runTool ("pcl_subsym_transfer", quote (dir.file ("in.pcd")) + " --result " + quote (dir.file ("det")) +
                                          " --from 1 -o " + quote (dir.file ("out.ply")));
  ASSERT_EQ (r.exit_code, 0) << r.err;
  EXPECT_NE (r.out.find ("intensity of label 1"), std::string::npos) << r.out;
  EXPECT_NE (r.out.find ("onto 100 points of 1 instances"), std::string::npos) << r.out;
  pcl::PCLPointCloud2 out;
  ASSERT_EQ (pcl::io::loadPLYFile (dir.file ("out.ply"), out), 0);
  ASSERT_EQ (out.width * out.height, 202u);
  const auto x = column (out, "x"), y = column (out, "y"), v = column (out, "intensity"), l = column (out, "label");
  ASSERT_EQ (v.size (), 202u);
  for (std::size_t i = 0; i < 200; ++i) {
    const int xi = static_cast<int> (i / 10), yi = static_cast<int> (i % 10);
    EXPECT_EQ (x[i], xi);
    EXPECT_EQ (y[i], yi);
    EXPECT_EQ (v[i], 100 * (xi % 10) + yi) << "row " << i;
    EXPECT_EQ (l[i], xi < 10 ? 1 : 2);
  }
  EXPECT_EQ (v[200], 5.0);
  EXPECT_EQ (v[201], 5.0);
  // The other way round, and as PCD: the same by symmetry.
  const RunResult back =
      runTool ("pcl_subsym_transfer", quote (dir.file ("in.pcd")) + " --result " + quote (dir.file ("det")) +
                                          " --from 2 -o " + quote (dir.file ("back.pcd")));
  ASSERT_EQ (back.exit_code, 0) << back.err;
  pcl::PCLPointCloud2 b;
  ASSERT_EQ (pcl::io::loadPCDFile (dir.file ("back.pcd"), b), 0);
  const auto bv = column (b, "intensity");
  ASSERT_EQ (bv.size (), 202u);
  for (std::size_t i = 0; i < 200; ++i)
    EXPECT_EQ (bv[i], -1.0) << "row " << i;
}

TEST (TransferTool, BadInputIsExit2WithoutOutput)
{
  ScratchDir dir ("transfer_bad");
  writeSmallScene (dir);
  const std::string in = quote (dir.file ("in.pcd")), det = " --result " + quote (dir.file ("det"));
  std::filesystem::create_directories (dir.file ("empty"));
  const std::vector<std::pair<std::string, std::string>> cases = {
      {quote (dir.file ("nope.pcd")) + det + " --from 1", dir.file ("nope.pcd") + ": no such file"},
      {quote (dir.file ("bare.pcd")) + det + " --from 1", dir.file ("bare.pcd") + ": has neither rgb nor intensity"},
      {in + det + " --from 1 --field curvature", dir.file ("in.pcd") + ": has no field 'curvature'"},
      {in + " --result " + quote (dir.file ("missing")) + " --from 1", dir.file ("missing") + ": no such directory"},
      {in + " --result " + quote (dir.file ("empty")) + " --from 1", dir.file ("empty/labels.pcd") + ": missing"},
      {in + " --field x --from 1" + det, "--field x"},
      {quote (dir.file ("short.pcd")) + det + " --from 1", dir.file ("det") + "/labels.pcd: has 202 rows but"},
      {in + det + " --from 7", dir.file ("det") + "/labels.pcd: --from 7: no instance has this label (present: 1-3)"},
      {in + det + " --from 0", dir.file ("det") + "/labels.pcd: --from 0: label 0 marks points in no instance"},
      {in + det + " --from 3", "--from 3: the instance belongs to no group"},
      {in + det + " --from 1 --neighbours 0", "'--neighbours'"},
      {in + det + " --from 1 --neighbours two", "'--neighbours'"},
      {in + det + " --from 1 --max-distance -1", "'--max-distance'"},
      {in + det + " --from 1 --combine median", "'--combine'"},
      {in + det, "missing --from"},
  };
  for (std::size_t c = 0; c < cases.size (); ++c) {
    SCOPED_TRACE (cases[c].second);
    const std::string out = dir.file ("out" + std::to_string (c) + ".ply");
    const RunResult r = runTool ("pcl_subsym_transfer", cases[c].first + " -o " + quote (out));
    EXPECT_EQ (r.exit_code, 2) << r.err;
    EXPECT_EQ (r.err.rfind ("error: ", 0), 0u) << r.err;
    EXPECT_NE (r.err.find (cases[c].second), std::string::npos) << r.err;
    EXPECT_EQ (std::count (r.err.begin (), r.err.end (), '\n'), 1) << r.err;
    EXPECT_FALSE (std::filesystem::exists (out));
  }
  // Nothing but the inputs is left behind.
  std::set<std::string> left;
  for (const auto& e : std::filesystem::directory_iterator (dir.path ()))
    left.insert (e.path ().filename ().string ());
  EXPECT_EQ (left, (std::set<std::string>{"in.pcd", "bare.pcd", "short.pcd", "det", "empty"}));
}
