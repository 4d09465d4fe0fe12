/*
 * Determinism of pcl_subsym_detect as a user sees it: the same input gives byte-identical
 * labels.pcd and the same report (timings aside) across runs and thread counts, and a
 * file whose rows are permuted gives the same groups and, row for row, the same labels.
 */
#include <gtest/gtest.h>

#include "tool_runner.h"

#include <pcl_subsym/io/json_util.h>
#include <pcl_subsym/point_types.h>
#include <pcl_subsym/synth/scenes.h>

#include <nlohmann/json.hpp>

#include <pcl/io/pcd_io.h>

#include <algorithm>
#include <numeric>
#include <random>

using namespace pcl_subsym;
using pcl_subsym::test::quote;
using pcl_subsym::test::readAll;
using pcl_subsym::test::runTool;
using pcl_subsym::test::ScratchDir;

namespace
{
/** The report without what may differ between runs of one input: the timings, and the
  * input's own name. */
std::string
stableReport (const std::string& path)
{
  const nlohmann::ordered_json report = json::parseFile (path);
  nlohmann::ordered_json out = nlohmann::ordered_json::object ();
  for (const auto& m : json::object (report).items ())
    if (m.key () != "timings_s" && m.key () != "input")
      out[m.key ()] = m.value ();
  return json::dump (out);
}

/** A noisy facade: the order dependence showed on noise (6 groups became 4 on a
  * permuted 60k sample), where ties and greedy choices matter most. */
const synth::Scene&
noisyFacade ()
{
  static const synth::Scene scene = [] {
    synth::SceneOptions o;
    o.scene = "facade";
    o.num_points = 60000;
    o.noise = 0.002;
    o.seed = 3;
    return synth::generateScene (o);
  }();
  return scene;
}

void
detect (const std::string& input, const std::string& outdir, const std::string& extra = "")
{
  const auto r = runTool ("pcl_subsym_detect", quote (input) + " -o " + quote (outdir) + extra);
  ASSERT_EQ (r.exit_code, 0) << r.err;
}
} // namespace

TEST (Determinism, SameInputSameBytesAtOneTwoAndFourThreads)
{
  ScratchDir dir ("determinism_threads");
  ASSERT_EQ (pcl::io::savePCDFileBinary (dir.file ("noisy.pcd"), noisyFacade ().cloud), 0);
  for (const int threads : {1, 2, 4}) {
    std::ofstream (dir.file ("t" + std::to_string (threads) + ".json"))
        << "{\"general\": {\"threads\": " << threads << "}}";
    detect (dir.file ("noisy.pcd"), dir.file ("out" + std::to_string (threads)),
            " --config " + quote (dir.file ("t" + std::to_string (threads) + ".json")));
  }
  detect (dir.file ("noisy.pcd"), dir.file ("again2"), " --config " + quote (dir.file ("t2.json")));
  const std::string labels = readAll (dir.file ("out1/labels.pcd"));
  ASSERT_FALSE (labels.empty ());
  const nlohmann::ordered_json report = json::parseFile (dir.file ("out1/report.json"));
  ASSERT_GT (report.at ("groups").size (), 0u) << "a scene without groups proves nothing";
  for (const char* other : {"out2", "out4", "again2"}) {
    SCOPED_TRACE (other);
    EXPECT_EQ (readAll (dir.file (std::string (other) + "/labels.pcd")), labels);
    // The parameters echo general.threads; everything else must agree.
    nlohmann::ordered_json a = json::parseFile (dir.file ("out1/report.json")),
                           b = json::parseFile (dir.file (std::string (other) + "/report.json"));
    EXPECT_EQ (json::dump (a.at ("groups")), json::dump (b.at ("groups")));
    EXPECT_EQ (readAll (dir.file (std::string (other) + "/labels.ply")), readAll (dir.file ("out1/labels.ply")));
  }
  EXPECT_EQ (stableReport (dir.file ("out2/report.json")), stableReport (dir.file ("again2/report.json")));
}

TEST (Determinism, APermutedFileGivesTheSameGroupsAndLabelsPerRow)
{
  ScratchDir dir ("determinism_order");
  const auto& scene = noisyFacade ();
  std::vector<std::size_t> perm (scene.cloud.size ());
  std::iota (perm.begin (), perm.end (), std::size_t (0));
  std::shuffle (perm.begin (), perm.end (), std::mt19937 (11));
  pcl::PointCloud<pcl::PointNormal> shuffled;
  for (const std::size_t i : perm)
    shuffled.push_back (scene.cloud[i]);
  ASSERT_EQ (pcl::io::savePCDFileBinary (dir.file ("a.pcd"), scene.cloud), 0);
  ASSERT_EQ (pcl::io::savePCDFileBinary (dir.file ("b.pcd"), shuffled), 0);
  detect (dir.file ("a.pcd"), dir.file ("a"));
  detect (dir.file ("b.pcd"), dir.file ("b"));
  EXPECT_EQ (stableReport (dir.file ("a/report.json")), stableReport (dir.file ("b/report.json")));
  pcl::PointCloud<PointInstanceLabel> la, lb;
  ASSERT_EQ (pcl::io::loadPCDFile (dir.file ("a/labels.pcd"), la), 0);
  ASSERT_EQ (pcl::io::loadPCDFile (dir.file ("b/labels.pcd"), lb), 0);
  ASSERT_EQ (la.size (), lb.size ());
  std::size_t labelled = 0, differ = 0;
  for (std::size_t r = 0; r < lb.size (); ++r) {
    const auto& p = lb[r];
    const auto& q = la[perm[r]];
    ASSERT_EQ (p.getVector3fMap (), q.getVector3fMap ()) << r;
    labelled += q.label != 0;
    differ += p.label != q.label || p.group != q.group;
    if (p.label && q.label == p.label)
      EXPECT_TRUE (p.u == q.u && p.v == q.v && p.w == q.w) << "row " << r;
  }
  EXPECT_GT (labelled, 1000u) << "a scene without instances proves nothing";
  EXPECT_EQ (differ, 0u);
}
