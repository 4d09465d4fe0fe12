/*
 * pcl_subsym_synth as a user runs it: the files of its contract, byte-identical
 * reruns, holes, every scene and sampling, and bad options (exit 2, one `error:` line,
 * no files).
 */
#include <gtest/gtest.h>

#include "tool_runner.h"

#include <pcl_subsym/io/json_util.h>
#include <pcl_subsym/point_types.h>
#include <pcl_subsym/synth/scenes.h>

#include <nlohmann/json.hpp>

#include <pcl/io/pcd_io.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <sstream>

using namespace pcl_subsym;
using namespace pcl_subsym::test;

namespace
{

/** The header lines of a PCD file up to and including DATA. */
std::vector<std::string>
pcdHeader (const std::string& path)
{
  std::istringstream in (readAll (path));
  std::vector<std::string> lines;
  std::string line;
  while (std::getline (in, line)) {
    lines.push_back (line);
    if (line.rfind ("DATA", 0) == 0)
      break;
  }
  return lines;
}

bool
hasLine (const std::vector<std::string>& lines, const std::string& wanted)
{
  return std::find (lines.begin (), lines.end (), wanted) != lines.end ();
}

std::string
synthArgs (const ScratchDir& dir, const std::string& extra)
{
  return "-o " + quote (dir.file ("scene.pcd")) + " --truth " + quote (dir.file ("truth")) + " " + extra;
}

} // namespace

TEST (SynthTool, WritesTheContractFilesFromTheLibrary)
{
  ScratchDir dir ("synth_files");
  const RunResult r =
      runTool ("pcl_subsym_synth", synthArgs (dir, "--scene facade --points 20000 --noise 0.002 --seed 4"));
  ASSERT_EQ (r.exit_code, 0) << r.err;
  EXPECT_TRUE (r.err.empty ()) << r.err;
  EXPECT_FALSE (std::filesystem::exists (dir.file ("truth_hole.pcd")));
  EXPECT_EQ (dir.count (), 3u);

  const auto h_cloud = pcdHeader (dir.file ("scene.pcd"));
  EXPECT_TRUE (hasLine (h_cloud, "FIELDS x y z normal_x normal_y normal_z curvature"));
  EXPECT_TRUE (hasLine (h_cloud, "TYPE F F F F F F F"));
  EXPECT_TRUE (hasLine (h_cloud, "POINTS 20000"));
  EXPECT_TRUE (hasLine (h_cloud, "DATA binary"));
  const auto h_truth = pcdHeader (dir.file ("truth.pcd"));
  EXPECT_TRUE (hasLine (h_truth, "FIELDS x y z instance tu tv tw"));
  EXPECT_TRUE (hasLine (h_truth, "SIZE 4 4 4 4 4 4 4"));
  EXPECT_TRUE (hasLine (h_truth, "TYPE F F F I F F F"));
  EXPECT_TRUE (hasLine (h_truth, "POINTS 20000"));
  EXPECT_TRUE (hasLine (h_truth, "DATA binary"));

  synth::SceneOptions o;
  o.scene = "facade";
  o.num_points = 20000;
  o.noise = 0.002;
  o.seed = 4;
  const synth::Scene scene = synth::generateScene (o);

  pcl::PointCloud<pcl::PointNormal> cloud;
  pcl::PointCloud<PointSynthTruth> truth;
  ASSERT_EQ (pcl::io::loadPCDFile (dir.file ("scene.pcd"), cloud), 0);
  ASSERT_EQ (pcl::io::loadPCDFile (dir.file ("truth.pcd"), truth), 0);
  ASSERT_EQ (cloud.size (), scene.cloud.size ());
  ASSERT_EQ (truth.size (), scene.truth.size ());
  for (std::size_t i = 0; i < cloud.size (); ++i) {
    ASSERT_EQ (std::memcmp (cloud[i].data, scene.cloud[i].data, 3 * sizeof (float)), 0) << i;
    ASSERT_EQ (std::memcmp (cloud[i].normal, scene.cloud[i].normal, 3 * sizeof (float)), 0) << i;
    ASSERT_EQ (std::memcmp (truth[i].data, scene.truth[i].data, 3 * sizeof (float)), 0) << i;
    ASSERT_EQ (truth[i].instance, scene.truth[i].instance) << i;
    ASSERT_EQ (std::memcmp (&truth[i].tu, &scene.truth[i].tu, 3 * sizeof (float)), 0) << i;
  }

  const nlohmann::ordered_json j = json::parseFile (dir.file ("truth.json"));
  EXPECT_EQ (json::asString (j.at ("scene")), "facade");
  EXPECT_EQ (json::asInt (j.at ("options").at ("points")), 20000);
  EXPECT_EQ (json::asNumber (j.at ("options").at ("noise")), 0.002);
  EXPECT_EQ (json::asNumber (j.at ("options").at ("hole")), 0.0);
  EXPECT_EQ (json::asInt (j.at ("options").at ("seed")), 4);
  EXPECT_EQ (json::asString (j.at ("options").at ("sampling")), "random");
  EXPECT_FALSE (j.contains ("scanner"));
  EXPECT_EQ (json::asInt (j.at ("num_points")), 20000);
  EXPECT_EQ (json::asNumber (j.at ("bbox_diagonal")), scene.bbox_diagonal);
  EXPECT_EQ (json::asNumber (j.at ("noise_sigma")), 0.002 * 22.0);
  EXPECT_TRUE (j.at ("hole").is_null ());
  EXPECT_EQ (json::asInt (j.at ("groups").at (0).at ("dimension")), 2);
  const nlohmann::ordered_json& insts = j.at ("instances");
  ASSERT_EQ (insts.size (), 15u);
  long long total = json::asInt (j.at ("num_background_points"));
  for (std::size_t i = 0; i < insts.size (); ++i) {
    const nlohmann::ordered_json& inst = insts[i];
    EXPECT_EQ (json::asInt (inst.at ("id")), static_cast<long long> (i + 1));
    EXPECT_EQ (json::asString (inst.at ("class")), "window");
    EXPECT_EQ (inst.at ("latent").size (), 2u);
    EXPECT_EQ (json::asNumber (inst.at ("latent").at (0)), scene.instances[i].latent[0]);
    EXPECT_EQ (json::asNumber (inst.at ("latent").at (1)), scene.instances[i].latent[1]);
    EXPECT_EQ (json::asNumber (inst.at ("diagonal")), scene.instances[i].diagonal);
    EXPECT_EQ (json::asNumber (inst.at ("transform").at (0).at (3)), scene.instances[i].origin.x ());
    total += json::asInt (inst.at ("num_points"));
  }
  EXPECT_EQ (total, 20000);
}

TEST (SynthTool, SameSeedSameBytesOtherSeedOtherLatents)
{
  ScratchDir a ("synth_a"), b ("synth_b"), c ("synth_c");
  const std::string opts = "--scene keyboard --points 20000 --noise 0.005 --hole 0.3 --seed 11";
  ASSERT_EQ (runTool ("pcl_subsym_synth", synthArgs (a, opts)).exit_code, 0);
  ASSERT_EQ (runTool ("pcl_subsym_synth", synthArgs (b, opts)).exit_code, 0);
  for (const char* f : {"scene.pcd", "truth.pcd", "truth.json", "truth_hole.pcd"}) {
    ASSERT_TRUE (std::filesystem::exists (a.file (f))) << f;
    EXPECT_EQ (readAll (a.file (f)), readAll (b.file (f))) << f << " differs between two runs";
  }
  ASSERT_EQ (
      runTool ("pcl_subsym_synth", synthArgs (c, "--scene keyboard --points 20000 --noise 0.005 --hole 0.3 --seed 12"))
          .exit_code,
      0);
  const nlohmann::ordered_json ja = json::parseFile (a.file ("truth.json")),
                               jc = json::parseFile (c.file ("truth.json"));
  ASSERT_EQ (ja.at ("instances").size (), jc.at ("instances").size ());
  std::size_t differ = 0;
  for (std::size_t i = 0; i < ja.at ("instances").size (); ++i)
    differ += json::asNumber (ja.at ("instances").at (i).at ("latent").at (1)) !=
              json::asNumber (jc.at ("instances").at (i).at ("latent").at (1));
  EXPECT_EQ (differ, ja.at ("instances").size ());
}

TEST (SynthTool, EverySceneAndSamplingMatchesTheLibraryAndRerunsToTheSameBytes)
{
  for (const auto& scene : synth::sceneNames ())
    for (const auto& sampling : synth::samplingNames ()) {
      SCOPED_TRACE (scene + " " + sampling);
      ScratchDir a ("synth_" + scene + "_" + sampling + "_a"), b ("synth_" + scene + "_" + sampling + "_b");
      const std::string opts = "--scene " + scene + " --sampling " + sampling + " --points 8000 --seed 6";
      const RunResult ra = runTool ("pcl_subsym_synth", synthArgs (a, opts));
      ASSERT_EQ (ra.exit_code, 0) << ra.err;
      EXPECT_NE (ra.out.find (sampling + " sampling"), std::string::npos) << ra.out;
      ASSERT_EQ (runTool ("pcl_subsym_synth", synthArgs (b, opts)).exit_code, 0);
      for (const char* f : {"scene.pcd", "truth.pcd", "truth.json"})
        EXPECT_EQ (readAll (a.file (f)), readAll (b.file (f))) << f << " differs between two runs";

      synth::SceneOptions o;
      o.scene = scene;
      o.sampling = sampling;
      o.num_points = 8000;
      o.seed = 6;
      const synth::Scene lib = synth::generateScene (o);
      pcl::PointCloud<PointSynthTruth> truth;
      ASSERT_EQ (pcl::io::loadPCDFile (a.file ("truth.pcd"), truth), 0);
      ASSERT_EQ (truth.size (), 8000u);
      for (std::size_t i = 0; i < truth.size (); ++i) {
        ASSERT_EQ (std::memcmp (truth[i].data, lib.truth[i].data, 3 * sizeof (float)), 0) << i;
        ASSERT_EQ (truth[i].instance, lib.truth[i].instance) << i;
      }
      const nlohmann::ordered_json j = json::parseFile (a.file ("truth.json"));
      EXPECT_EQ (json::asString (j.at ("scene")), scene);
      EXPECT_EQ (json::asString (j.at ("options").at ("sampling")), sampling);
      EXPECT_EQ (j.at ("instances").size (), static_cast<std::size_t> (synth::sceneInstanceCount (scene)));
      EXPECT_EQ (json::asString (j.at ("groups").at (0).at ("class")), lib.instances[0].class_name);
      EXPECT_EQ (j.at ("groups").at (0).at ("latent_names").size (), 2u);
      EXPECT_EQ (j.at ("instances").at (0).at ("transform").size (), 4u);
      EXPECT_EQ (j.contains ("scanner"), sampling == "scanline");
      if (sampling == "scanline") {
        const nlohmann::ordered_json& st = j.at ("scanner");
        EXPECT_EQ (json::asNumber (st.at ("step")), lib.scanner.step);
        EXPECT_EQ (json::asNumber (st.at ("elevation0")), lib.scanner.elevation0);
        EXPECT_EQ (json::asNumber (st.at ("position").at (2)), lib.scanner.position.z ());
        EXPECT_GE (json::asInt (st.at ("num_hits")), 8000);
        EXPECT_EQ (json::asInt (st.at ("rows")), lib.scanner.rows);
      }
    }
}

TEST (SynthTool, HolePointsGoToTheirOwnFile)
{
  ScratchDir dir ("synth_hole");
  const RunResult r =
      runTool ("pcl_subsym_synth", synthArgs (dir, "--scene facade --points 20000 --hole 0.4 --hole-instance 7"));
  ASSERT_EQ (r.exit_code, 0) << r.err;
  pcl::PointCloud<pcl::PointNormal> cloud;
  pcl::PointCloud<PointSynthTruth> truth, hole;
  ASSERT_EQ (pcl::io::loadPCDFile (dir.file ("scene.pcd"), cloud), 0);
  ASSERT_EQ (pcl::io::loadPCDFile (dir.file ("truth.pcd"), truth), 0);
  ASSERT_EQ (pcl::io::loadPCDFile (dir.file ("truth_hole.pcd"), hole), 0);
  EXPECT_TRUE (hasLine (pcdHeader (dir.file ("truth_hole.pcd")), "FIELDS x y z instance tu tv tw"));
  EXPECT_EQ (cloud.size (), truth.size ());
  EXPECT_EQ (truth.size () + hole.size (), 20000u);
  std::size_t kept = 0;
  for (const auto& p : truth)
    kept += p.instance == 7;
  for (const auto& p : hole)
    EXPECT_EQ (p.instance, 7);
  EXPECT_EQ (hole.size (), static_cast<std::size_t> (std::llround (0.4 * (kept + hole.size ()))));
  const nlohmann::ordered_json j = json::parseFile (dir.file ("truth.json"));
  EXPECT_EQ (json::asInt (j.at ("hole").at ("instance")), 7);
  EXPECT_EQ (json::asInt (j.at ("hole").at ("num_points")), static_cast<long long> (hole.size ()));
  EXPECT_EQ (json::asInt (j.at ("instances").at (6).at ("num_points")), static_cast<long long> (kept));
  EXPECT_EQ (json::asInt (j.at ("instances").at (6).at ("num_hole_points")), static_cast<long long> (hole.size ()));
}

TEST (SynthTool, BadOptionsExitTwoAndWriteNothing)
{
  ScratchDir dir ("synth_bad");
  const std::string o = " -o " + quote (dir.file ("scene.pcd")), t = " --truth " + quote (dir.file ("truth"));
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"--scene cathedral" + o + t, "unknown scene"},
      {"--scene facade --points 0" + o + t, "--points"},
      {"--scene facade --points -10" + o + t, "--points"},
      {"--scene facade --points 12x" + o + t, "--points"},
      {"--scene facade --points 100000000000" + o + t, "--points"},
      {"--scene facade --noise -0.01" + o + t, "--noise"},
      {"--scene facade --noise nan" + o + t, "--noise"},
      {"--scene facade --hole 1" + o + t, "--hole"},
      {"--scene facade --hole 1.5" + o + t, "--hole"},
      {"--scene facade --hole -0.2" + o + t, "--hole"},
      {"--scene facade --hole 0.2 --hole-instance 16" + o + t, "--hole-instance"},
      {"--scene facade --seed -1" + o + t, "--seed"},
      {"--scene facade --sampling bogus" + o + t, "unknown sampling 'bogus' (known: random, grid, scanline)"},
      {"--scene facade" + o + t + " --sampling", "--sampling"},
      {"--scene ornaments --hole 0.2 --hole-instance 12" + o + t, "--hole-instance"},
      {"--scene facade" + t, "-o"},
      {"--scene facade" + o, "--truth"},
      {o.substr (1) + t, "--scene"},
      {"--scene facade --bogus 3" + o + t, "--bogus"},
      {"--scene facade extra" + o + t, "extra"},
      {"--scene facade -o " + quote (dir.file ("scene.ply")) + t, ".pcd"},
      {"--scene facade -o " + quote (dir.file ("truth.pcd")) + t, "same file"},
      {"--scene facade -o " + quote (dir.file ("missing/scene.pcd")) + t, "does not exist"},
      {"--scene facade" + o + " --truth " + quote (dir.file ("missing/truth")), "does not exist"},
  };
  for (const auto& c : cases) {
    const RunResult r = runTool ("pcl_subsym_synth", c.first);
    EXPECT_EQ (r.exit_code, 2) << c.first << "\n" << r.err;
    EXPECT_EQ (r.err.rfind ("error: ", 0), 0u) << c.first << "\n" << r.err;
    EXPECT_EQ (std::count (r.err.begin (), r.err.end (), '\n'), 1) << r.err;
    EXPECT_NE (r.err.find (c.second), std::string::npos) << c.first << "\n" << r.err;
    EXPECT_EQ (dir.count (), 0u) << c.first << " left files behind";
  }
}

TEST (SynthTool, HelpAndList)
{
  const RunResult help = runTool ("pcl_subsym_synth", "--help");
  EXPECT_EQ (help.exit_code, 0);
  for (const char* opt : {"--scene", "--output", "--truth", "--points", "--noise", "--hole", "--seed", "--sampling",
                          "--list", "scanline", "mullions", "ornaments"})
    EXPECT_NE (help.out.find (opt), std::string::npos) << opt;
  const RunResult list = runTool ("pcl_subsym_synth", "--list");
  EXPECT_EQ (list.exit_code, 0);
  for (const auto& name : synth::sceneNames ())
    EXPECT_NE (list.out.find (name + "  " + std::to_string (synth::sceneInstanceCount (name)) + " instances"),
               std::string::npos)
        << name;
  EXPECT_NE (list.out.find ("samplings: random grid scanline"), std::string::npos) << list.out;
}
