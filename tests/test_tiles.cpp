/*
 * Tiling a scan: PointRecordStream against files of every streamed format, and the
 * pcl_subsym_tile → pcl_subsym_detect per tile → pcl_subsym_merge chain against the
 * truth of a synthetic facade.
 */
#include "scoring/scorer.h"
#include "tool_runner.h"

#include <pcl_subsym/io/cloud_io.h>
#include <pcl_subsym/io/json_util.h>
#include <pcl_subsym/io/las_io.h>
#include <pcl_subsym/io/point_stream.h>
#include <pcl_subsym/synth/scenes.h>

#include <nlohmann/json.hpp>

#include <pcl/conversions.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/point_types.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <random>
#include <set>

using namespace pcl_subsym;
using pcl_subsym::test::runTool;
using pcl_subsym::test::ScratchDir;

namespace
{

/** 500 points with an intensity each, positions on a known grid. */
pcl::PointCloud<pcl::PointXYZI>
knownCloud ()
{
  pcl::PointCloud<pcl::PointXYZI> c;
  for (int i = 0; i < 500; ++i) {
    pcl::PointXYZI p;
    p.x = 0.25f * static_cast<float> (i % 25);
    p.y = 0.5f * static_cast<float> (i / 25);
    p.z = 0.125f * static_cast<float> (i % 7);
    p.intensity = static_cast<float> (i);
    c.push_back (p);
  }
  return c;
}

/** Stream the file; positions and the record bytes of every row. */
void
streamAll (const std::string& path, std::vector<Eigen::Vector3d>& xyz, std::vector<std::string>& records,
           PointRecordStream*& keep)
{
  static std::unique_ptr<PointRecordStream> stream;
  stream.reset (new PointRecordStream (path));
  keep = stream.get ();
  Eigen::Vector3d p;
  std::string_view r;
  while (stream->next (p, r)) {
    xyz.push_back (p);
    records.emplace_back (r);
  }
}

/** Every fourth row written back through header () + records, and read by loadFileRows. */
void
checkRoundTrip (const std::string& path, const std::string& subset_path)
{
  std::vector<Eigen::Vector3d> xyz;
  std::vector<std::string> records;
  PointRecordStream* s = nullptr;
  streamAll (path, xyz, records, s);
  const pcl::PointCloud<pcl::PointXYZI> known = knownCloud ();
  ASSERT_EQ (xyz.size (), known.size ()) << path;
  for (std::size_t i = 0; i < known.size (); ++i) {
    EXPECT_NEAR (xyz[i].x (), known[i].x, 1e-4) << path << " row " << i;
    EXPECT_NEAR (xyz[i].y (), known[i].y, 1e-4) << path << " row " << i;
    EXPECT_NEAR (xyz[i].z (), known[i].z, 1e-4) << path << " row " << i;
  }
  RecordStats stats;
  std::string body;
  std::vector<std::size_t> kept;
  for (std::size_t i = 0; i < records.size (); i += 4) {
    s->accumulate (stats, xyz[i], records[i]);
    body += records[i];
    kept.push_back (i);
  }
  {
    std::ofstream f (subset_path, std::ios::binary);
    const std::string h = s->header (stats);
    f.write (h.data (), static_cast<std::streamsize> (h.size ()));
    f.write (body.data (), static_cast<std::streamsize> (body.size ()));
  }
  const pcl::PCLPointCloud2 blob = loadFileRows (subset_path);
  ASSERT_EQ (blob.width * blob.height, kept.size ()) << subset_path;
  const pcl::PCLPointField* fx = blobField (blob, "x");
  const pcl::PCLPointField* fi = blobField (blob, "intensity");
  ASSERT_TRUE (fx);
  for (std::size_t k = 0; k < kept.size (); ++k) {
    EXPECT_NEAR (blobFieldValue (blob, *fx, k), known[kept[k]].x, 1e-4) << subset_path;
    if (fi) // XYZ text keeps only positions in loadFileRows
      EXPECT_NEAR (blobFieldValue (blob, *fi, k), known[kept[k]].intensity, 1e-3) << subset_path;
  }
}

} // namespace

TEST (PointRecordStream, EveryFormatStreamsItsRowsAndWritesSubsetsBack)
{
  ScratchDir dir ("stream");
  const auto c = knownCloud ();
  ASSERT_EQ (pcl::io::savePCDFileASCII (dir.file ("a.pcd"), c), 0);
  ASSERT_EQ (pcl::io::savePCDFileBinary (dir.file ("b.pcd"), c), 0);
  ASSERT_EQ (pcl::io::savePLYFileASCII (dir.file ("a.ply"), c), 0);
  ASSERT_EQ (pcl::io::savePLYFileBinary (dir.file ("b.ply"), c), 0);
  pcl::PCLPointCloud2 blob;
  pcl::toPCLPointCloud2 (c, blob);
  writeLas (dir.file ("a.las"), blob, 1, 2);
  writeLas (dir.file ("b.las"), blob, 7, 4);
  {
    std::ofstream f (dir.file ("a.xyz"));
    f << "x y z intensity\n# a comment\n";
    for (const auto& p : c)
      f << p.x << ' ' << p.y << ' ' << p.z << ' ' << p.intensity << "\n";
  }
  for (const char* name : {"a.pcd", "b.pcd", "a.ply", "b.ply", "a.las", "b.las", "a.xyz"}) {
    SCOPED_TRACE (name);
    checkRoundTrip (dir.file (name), dir.file (std::string ("subset_") + name));
  }
}

TEST (PointRecordStream, BigEndianPlyAndLasReturnsInTheHeader)
{
  ScratchDir dir ("stream_be");
  {
    std::ofstream f (dir.file ("be.ply"), std::ios::binary);
    f << "ply\nformat binary_big_endian 1.0\nelement vertex 2\nproperty double x\nproperty double y\n"
         "property double z\nproperty uchar k\nend_header\n";
    const double v[2][3] = {{1.5, -2.0, 3.25}, {7.0, 8.0, -9.5}};
    for (int i = 0; i < 2; ++i) {
      for (int a = 0; a < 3; ++a) {
        std::uint64_t bits;
        std::memcpy (&bits, &v[i][a], 8);
        for (int b = 7; b >= 0; --b)
          f.put (static_cast<char> ((bits >> (8 * b)) & 0xff));
      }
      f.put (static_cast<char> (40 + i));
    }
  }
  PointRecordStream s (dir.file ("be.ply"));
  Eigen::Vector3d p;
  std::string_view r;
  ASSERT_TRUE (s.next (p, r));
  EXPECT_EQ (p, Eigen::Vector3d (1.5, -2.0, 3.25));
  EXPECT_EQ (r.size (), 25u);
  ASSERT_TRUE (s.next (p, r));
  EXPECT_EQ (p, Eigen::Vector3d (7.0, 8.0, -9.5));
  EXPECT_FALSE (s.next (p, r));

  // LAS: the subset's header counts its points by return and bounds them.
  pcl::PCLPointCloud2 blob;
  pcl::PointCloud<pcl::PointXYZ> c;
  for (int i = 0; i < 6; ++i)
    c.push_back (pcl::PointXYZ (static_cast<float> (i), 2.0f * i, -1.0f * i));
  pcl::toPCLPointCloud2 (c, blob);
  writeLas (dir.file ("r.las"), blob, 6, 4);
  PointRecordStream las (dir.file ("r.las"));
  RecordStats stats;
  while (las.next (p, r))
    if (p.x () >= 2.0)
      las.accumulate (stats, p, r);
  EXPECT_EQ (stats.count, 4u);
  EXPECT_EQ (stats.min, Eigen::Vector3d (2, 4, -5));
  EXPECT_EQ (stats.max, Eigen::Vector3d (5, 10, -2));
}

TEST (PointRecordStream, RefusesWhatCannotBeStreamedWithAClearError)
{
  ScratchDir dir ("stream_bad");
  const auto c = knownCloud ();
  ASSERT_EQ (pcl::io::savePCDFileBinaryCompressed (dir.file ("c.pcd"), c), 0);
  const auto message = [] (const std::string& path) {
    try {
      PointRecordStream s (path);
      Eigen::Vector3d p;
      std::string_view r;
      while (s.next (p, r)) {
      }
    }
    catch (const InputError& e) {
      return std::string (e.what ());
    }
    return std::string ();
  };
  EXPECT_NE (message (dir.file ("c.pcd")).find ("binary_compressed"), std::string::npos);
  {
    std::ofstream f (dir.file ("faces_first.ply"));
    f << "ply\nformat ascii 1.0\nelement face 0\nproperty list uchar int vertex_indices\nelement vertex 1\n"
         "property float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n";
  }
  EXPECT_NE (message (dir.file ("faces_first.ply")).find ("first element"), std::string::npos);
  {
    std::ofstream f (dir.file ("short.pcd"), std::ios::binary);
    f << "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 10\nHEIGHT 1\nPOINTS 10\n"
         "DATA binary\n";
    f << std::string (12 * 9, '\0');
  }
  EXPECT_NE (message (dir.file ("short.pcd")).find ("truncated"), std::string::npos);
  {
    std::ofstream f (dir.file ("word.pcd"));
    f << "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\n"
         "DATA ascii\n1 2 3\n4 five 6\n";
  }
  EXPECT_NE (message (dir.file ("word.pcd")).find ("line 11: 'five' is not a number"), std::string::npos)
      << message (dir.file ("word.pcd"));
  {
    std::ofstream f (dir.file ("m.obj"));
    f << "v 0 0 0\n";
  }
  EXPECT_NE (message (dir.file ("m.obj")).find ("unknown or unstreamable"), std::string::npos);
  {
    // A 64-bit integer field: refused as the whole-file reader refuses it.
    std::ofstream f (dir.file ("u8.pcd"), std::ios::binary);
    f << "VERSION 0.7\nFIELDS x y z t\nSIZE 4 4 4 8\nTYPE F F F U\nCOUNT 1 1 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\n"
         "DATA binary\n";
    f << std::string (20, '\0');
  }
  EXPECT_NE (message (dir.file ("u8.pcd")).find ("of type U and size 8"), std::string::npos)
      << message (dir.file ("u8.pcd"));
}

namespace
{
struct TiledFacade
{
  ScratchDir dir{"tiles"};
  synth::Scene scene;
  TiledFacade ()
  {
    synth::SceneOptions o;
    o.scene = "facade";
    o.num_points = 100000;
    o.seed = 1;
    scene = synth::generateScene (o);
    EXPECT_EQ (pcl::io::savePCDFileBinary (dir.file ("facade.pcd"), scene.cloud), 0);
  }
  std::string
  path (const std::string& name) const
  {
    return dir.file (name);
  }
};

/** pcl_subsym_detect on every tile of TILEDIR f.path ("T") into its results folder, as
  * scripts/run_tiles.py runs it; the first failure's stderr, or empty. */
std::string
detectEveryTile (const TiledFacade& f, const nlohmann::ordered_json& manifest)
{
  for (std::size_t t = 0; t < manifest.at ("tiles").size (); ++t) {
    const nlohmann::ordered_json& jt = manifest.at ("tiles").at (t);
    const auto r = runTool ("pcl_subsym_detect", f.path ("T/" + json::asString (jt.at ("file"))) + " -o " +
                                                     f.path ("T/results/" + json::asString (jt.at ("name"))));
    if (r.exit_code != 0)
      return json::asString (jt.at ("name")) + ": " + r.err;
  }
  return "";
}

std::vector<std::uint64_t>
readRows (const std::string& path)
{
  std::ifstream f (path, std::ios::binary);
  std::vector<std::uint64_t> rows;
  std::uint64_t r;
  while (f.read (reinterpret_cast<char*> (&r), 8))
    rows.push_back (r);
  return rows;
}
} // namespace

TEST (TileTool, EveryRowIsInItsCoreTileAndInExactlyTheNeighboursItsOverlapReaches)
{
  TiledFacade f;
  const auto run = runTool ("pcl_subsym_tile", f.path ("facade.pcd") + " -o " + f.path ("T") + " --tile-size 8");
  ASSERT_EQ (run.exit_code, 0) << run.err;
  const nlohmann::ordered_json m = json::parseFile (f.path ("T/manifest.json"));
  EXPECT_EQ (json::asInt (m.at ("num_points")), 100000);
  EXPECT_EQ (json::asString (m.at ("plane")), "xy");         // the facade's wall: 22 x 13, 0.95 deep
  EXPECT_DOUBLE_EQ (json::asNumber (m.at ("overlap")), 2.0); // a quarter of the tile
  const double half = 1.0;
  std::vector<int> core_count (100000, 0);
  std::size_t stored = 0;
  const nlohmann::ordered_json& tiles = m.at ("tiles");
  ASSERT_EQ (tiles.size (), 6u); // 3 x 2 cells of 8 over 22 x 13
  for (std::size_t t = 0; t < tiles.size (); ++t) {
    const nlohmann::ordered_json& jt = tiles[t];
    const std::vector<std::uint64_t> rows = readRows (f.path ("T/" + json::asString (jt.at ("rows_file"))));
    ASSERT_EQ (rows.size (), static_cast<std::size_t> (json::asInt (jt.at ("num_points"))));
    ASSERT_TRUE (std::is_sorted (rows.begin (), rows.end ()));
    const double lo0 = json::asNumber (jt.at ("core_min").at (0)), lo1 = json::asNumber (jt.at ("core_min").at (1));
    const double hi0 = json::asNumber (jt.at ("core_max").at (0)), hi1 = json::asNumber (jt.at ("core_max").at (1));
    // The tile file holds exactly the input's records of those rows.
    const pcl::PCLPointCloud2 blob = loadFileRows (f.path ("T/" + json::asString (jt.at ("file"))));
    ASSERT_EQ (blob.width, rows.size ());
    pcl::PointCloud<pcl::PointNormal> tile;
    pcl::fromPCLPointCloud2 (blob, tile);
    std::set<std::uint64_t> in_tile (rows.begin (), rows.end ());
    for (std::size_t k = 0; k < rows.size (); ++k) {
      const auto& a = tile[k];
      const auto& b = f.scene.cloud[rows[k]];
      ASSERT_TRUE (a.x == b.x && a.y == b.y && a.z == b.z && a.normal_x == b.normal_x);
    }
    // Membership is exactly "inside the core cell grown by half the overlap", with the
    // grid's outer cells reaching to the data's bounds.
    const bool first0 = json::asInt (jt.at ("cell").at (0)) == 0, first1 = json::asInt (jt.at ("cell").at (1)) == 0;
    const bool last0 = json::asInt (jt.at ("cell").at (0)) == 2, last1 = json::asInt (jt.at ("cell").at (1)) == 1;
    for (std::size_t r = 0; r < f.scene.cloud.size (); ++r) {
      const double u = f.scene.cloud[r].x, v = f.scene.cloud[r].y;
      const bool inside = (first0 || u >= lo0 - half) && (last0 || u < hi0 + half) && (first1 || v >= lo1 - half) &&
                          (last1 || v < hi1 + half);
      ASSERT_EQ (inside, in_tile.count (r) == 1) << "tile " << t << " row " << r;
      const bool core = (first0 || u >= lo0) && (last0 || u < hi0) && (first1 || v >= lo1) && (last1 || v < hi1);
      core_count[r] += core;
    }
    stored += rows.size ();
    EXPECT_EQ (json::asInt (jt.at ("num_core_points")),
               static_cast<long long> (std::count_if (rows.begin (), rows.end (), [&] (std::uint64_t r) {
                 const double u = f.scene.cloud[r].x, v = f.scene.cloud[r].y;
                 return (first0 || u >= lo0) && (last0 || u < hi0) && (first1 || v >= lo1) && (last1 || v < hi1);
               })));
  }
  EXPECT_TRUE (std::all_of (core_count.begin (), core_count.end (), [] (int c) { return c == 1; }));
  EXPECT_GT (stored, 100000u);
}

TEST (TileTool, BadUsageIsExitTwoWithNothingWritten)
{
  TiledFacade f;
  std::filesystem::create_directories (f.path ("full"));
  std::ofstream (f.path ("full/other.txt")) << "x";
  auto r = runTool ("pcl_subsym_tile", f.path ("facade.pcd") + " -o " + f.path ("full"));
  EXPECT_EQ (r.exit_code, 2);
  EXPECT_NE (r.err.find ("not empty"), std::string::npos) << r.err;
  r = runTool ("pcl_subsym_tile", f.path ("facade.pcd") + " -o " + f.path ("T1") + " --tile-size 4 --overlap 4");
  EXPECT_EQ (r.exit_code, 2);
  EXPECT_NE (r.err.find ("not less than the tile size"), std::string::npos) << r.err;
  EXPECT_FALSE (std::filesystem::exists (f.path ("T1")));
  r = runTool ("pcl_subsym_tile", f.path ("missing.pcd") + " -o " + f.path ("T2"));
  EXPECT_EQ (r.exit_code, 2);
  EXPECT_NE (r.err.find ("error: "), std::string::npos);
  EXPECT_FALSE (std::filesystem::exists (f.path ("T2")));
  for (const char* size : {"1e-6", "1e-17"}) { // the second would overflow an integer grid size
    r = runTool ("pcl_subsym_tile", f.path ("facade.pcd") + " -o " + f.path ("T3") + " --tile-size " + size);
    EXPECT_EQ (r.exit_code, 2) << size;
    EXPECT_NE (r.err.find ("tiles (at most"), std::string::npos) << r.err;
    EXPECT_FALSE (std::filesystem::exists (f.path ("T3")));
  }
  // What a killed run leaves (its staging folder) does not make TILEDIR "not empty".
  std::filesystem::create_directories (f.path ("T4/.pcl_subsym_staging.99999"));
  std::ofstream (f.path ("T4/.pcl_subsym_staging.99999/tile_0000_0000.pcd")) << "partial";
  r = runTool ("pcl_subsym_tile", f.path ("facade.pcd") + " -o " + f.path ("T4") + " --tile-size 11");
  EXPECT_EQ (r.exit_code, 0) << r.err;
  EXPECT_FALSE (std::filesystem::exists (f.path ("T4/.pcl_subsym_staging.99999")));
}

TEST (MergeTool, TiledFacadeGivesTheWindowsOnceInOneGroup)
{
  TiledFacade f;
  auto r = runTool ("pcl_subsym_tile", f.path ("facade.pcd") + " -o " + f.path ("T") + " --tile-size 11");
  ASSERT_EQ (r.exit_code, 0) << r.err;
  const nlohmann::ordered_json m = json::parseFile (f.path ("T/manifest.json"));
  ASSERT_EQ (m.at ("tiles").size (), 4u);
  // Without results the merge refuses, naming the tiles.
  r = runTool ("pcl_subsym_merge", f.path ("T") + " -o " + f.path ("M"));
  EXPECT_EQ (r.exit_code, 2);
  EXPECT_NE (r.err.find ("4 of 4 tiles have no result (tile_0000_0000"), std::string::npos) << r.err;
  EXPECT_FALSE (std::filesystem::exists (f.path ("M")));
  ASSERT_EQ (detectEveryTile (f, m), "");
  r = runTool ("pcl_subsym_merge", f.path ("T") + " -o " + f.path ("M"));
  ASSERT_EQ (r.exit_code, 0) << r.err;
  const nlohmann::ordered_json report = json::parseFile (f.path ("M/report.json"));
  EXPECT_EQ (json::asInt (report.at ("num_points")), 100000);
  ASSERT_EQ (report.at ("groups").size (), 1u);
  pcl::PointCloud<PointInstanceLabel> labels;
  ASSERT_EQ (pcl::io::loadPCDFile (f.path ("M/labels.pcd"), labels), 0);
  ASSERT_EQ (labels.size (), f.scene.cloud.size ());
  for (std::size_t i = 0; i < labels.size (); ++i)
    ASSERT_TRUE (labels[i].x == f.scene.cloud[i].x && labels[i].y == f.scene.cloud[i].y);
  std::set<std::uint32_t> ids;
  const nlohmann::ordered_json& insts = report.at ("groups").at (0).at ("instances");
  for (std::size_t k = 0; k < insts.size (); ++k)
    EXPECT_TRUE (ids.insert (static_cast<std::uint32_t> (json::asInt (insts[k].at ("label")))).second);
  const auto s = scoring::scoreDetection (labels, f.scene.truth, scoring::sceneDiagonals (f.scene));
  // The untiled run finds all 15 windows (F1 1); cut into 4 tiles, each window is kept
  // once from the tile that holds its centre.
  EXPECT_EQ (s.true_positives, 15);
  EXPECT_EQ (s.predicted_instances, 15);
  EXPECT_LE (s.median_correspondence_error, 0.05);

  // A tile whose detection was skipped (exit 2) leaves its rows unlabelled.
  const std::string skipped = json::asString (m.at ("tiles").at (3).at ("name"));
  std::filesystem::remove_all (f.path ("T/results/" + skipped));
  std::filesystem::create_directories (f.path ("T/results/" + skipped));
  std::ofstream (f.path ("T/results/" + skipped + "/skipped.json")) << "{\"exit_code\": 2, \"error\": \"x\"}\n";
  r = runTool ("pcl_subsym_merge", f.path ("T") + " -o " + f.path ("M2"));
  ASSERT_EQ (r.exit_code, 0) << r.err;
  EXPECT_EQ (json::asInt (json::parseFile (f.path ("M2/report.json")).at ("merge").at ("tiles_skipped")), 1);
}

TEST (MergeTool, GeoreferencedLasTilesMergeIntoOneGroup)
{
  // A facade at UTM-like coordinates: in float, 5e5 is resolved to 0.03, about the point
  // spacing; the merge must keep the precision the tiles' records have.
  TiledFacade f;
  pcl::PCLPointCloud2 blob;
  pcl::PointCloud<pcl::PointXYZ> shifted;
  for (const auto& p : f.scene.cloud)
    shifted.push_back (pcl::PointXYZ (p.x, p.y, p.z));
  pcl::toPCLPointCloud2 (shifted, blob);
  // x y z as doubles with the offset added exactly.
  pcl::PCLPointCloud2 geo;
  geo.height = 1;
  geo.width = blob.width;
  for (const char* name : {"x", "y", "z"}) {
    pcl::PCLPointField fld;
    fld.name = name;
    fld.offset = static_cast<std::uint32_t> (8 * geo.fields.size ());
    fld.datatype = pcl::PCLPointField::FLOAT64;
    fld.count = 1;
    geo.fields.push_back (fld);
  }
  geo.point_step = 24;
  geo.row_step = geo.point_step * geo.width;
  geo.data.resize (geo.row_step);
  const double offset[3] = {500000.0, 4000000.0, 100.0};
  for (std::size_t i = 0; i < shifted.size (); ++i) {
    const double v[3] = {shifted[i].x + offset[0], shifted[i].y + offset[1], shifted[i].z + offset[2]};
    std::memcpy (&geo.data[i * 24], v, 24);
  }
  writeLas (f.path ("geo.las"), geo, 6, 4);
  auto r = runTool ("pcl_subsym_tile", f.path ("geo.las") + " -o " + f.path ("T") + " --tile-size 11");
  ASSERT_EQ (r.exit_code, 0) << r.err;
  const nlohmann::ordered_json m = json::parseFile (f.path ("T/manifest.json"));
  for (std::size_t t = 0; t < m.at ("tiles").size (); ++t)
    EXPECT_EQ (json::asString (m.at ("tiles").at (t).at ("file")),
               json::asString (m.at ("tiles").at (t).at ("name")) + ".las");
  ASSERT_EQ (detectEveryTile (f, m), "");
  r = runTool ("pcl_subsym_merge", f.path ("T") + " -o " + f.path ("M"));
  ASSERT_EQ (r.exit_code, 0) << r.err;
  const nlohmann::ordered_json report = json::parseFile (f.path ("M/report.json"));
  EXPECT_EQ (report.at ("groups").size (), 1u) << json::dump (report.at ("merge"));
  pcl::PointCloud<PointInstanceLabel> labels;
  ASSERT_EQ (pcl::io::loadPCDFile (f.path ("M/labels.pcd"), labels), 0);
  ASSERT_EQ (labels.size (), f.scene.cloud.size ());
  EXPECT_NEAR (labels[0].x, shifted[0].x + offset[0], 0.07);
  const auto s = scoring::scoreDetection (labels, f.scene.truth, scoring::sceneDiagonals (f.scene));
  EXPECT_EQ (s.true_positives, 15);
}
