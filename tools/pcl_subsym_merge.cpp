/*
 * pcl_subsym_merge TILEDIR -o OUTDIR [--max-mahalanobis D] [--min-iou F] [-v]
 *
 * Join the per-tile detections of a tiled scan (pcl_subsym_tile, then
 * scripts/run_tiles.py) into one result for the whole scan, under the contract of a
 * single pcl_subsym_detect: OUTDIR/report.json, OUTDIR/labels.pcd (one row per input
 * row, in input order) and OUTDIR/labels.ply.
 *
 *  1. Instances. An instance is kept from the tile whose core cell holds its centroid
 *     (in the tiling plane): a part no larger than the overlap is whole there, and its
 *     cut copies in the neighbours' margins are dropped. Of the kept ones, an instance
 *     that covers the same input rows as a larger kept one (IoU ≥ --min-iou, 0.5) is the
 *     same instance found twice and is dropped too; a row claimed by two kept instances
 *     stays with the larger.
 *  2. Groups. Every tile group gets a subspace model of its own instances: the points
 *     of each instance that correspond (nearest u v w) to a sample of the reference's
 *     points, Procrustes and PCA with every mode the instances show (SubspaceModel), σ the sampling's own uncertainty (one
 *     mean spacing of the tile's points per point). Two groups of different tiles are one shape space when
 *     the reference of one, registered rigidly onto the other's mean shape (ICP from four
 *     turns about the plane's normal), projects onto the other's subspace within
 *     Mahalanobis --max-mahalanobis (3, the paper's rejection threshold), in both
 *     directions. Groups, largest first, join the set whose first (largest) group they
 *     agree with best, or start their own.
 *  3. A merged group needs as many complete kept instances as the detection asks of a
 *     group (matching.min_complete_instances in the tiles' reports, 3); fewer are left
 *     unlabelled. Each merged group keeps the reference of its largest member;
 *     the other members' u v w are carried onto it through the registration, and the
 *     group's model (dimension, eigenvalues, every instance's transform, coefficients
 *     and Mahalanobis distance) is built again from all its kept instances. Labels are
 *     numbered over the whole scan.
 */
#include "detection_run.h"
#include "tool_common.h"

#include <pcl_subsym/io/cloud_io.h>
#include <pcl_subsym/io/input_error.h>
#include <pcl_subsym/io/json_util.h>
#include <pcl_subsym/io/point_stream.h>
#include <pcl_subsym/subspace/subspace_model.h>

#include <pcl/common/io.h>
#include <pcl/console/time.h>
#include <pcl/conversions.h>
#include <pcl/io/pcd_io.h>
#include <pcl/kdtree/kdtree_flann.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <limits>
#include <map>

using namespace pcl_subsym;
namespace fs = std::filesystem;

namespace
{

/** Reference points sampled for a group's model: enough for the shape, few enough that
  * the pairwise registrations stay cheap. */
constexpr std::size_t kModelColumns = 256;
/** Groups whose references differ in size by more than this factor are not compared
  * (the paper's length ratio for matching edges is 3; whole parts are much closer). */
constexpr double kMaxSizeRatio = 1.5;
constexpr int kIcpIterations = 40;
/** Rounds of the subspace registration after the rigid one. */
constexpr int kSubspaceIterations = 20;
/** Samples whose displacements (inverse squared distance weights) carry a point's u v w
  * from its group's reference onto the merged group's: a smooth map between the samples. */
constexpr int kDisplacementNeighbours = 6;
/** Complete instances a group needs when the tiles' reports do not say (the pipeline's
  * matching.min_complete_instances). */
constexpr int kDefaultMinComplete = 3;
/** An instance outside its tile's core that shares this fraction of its rows with kept
  * instances is a copy of them. */
constexpr double kSpareOverlap = 0.1;
/** Points whose nearest-neighbour distance estimates a tile's spacing. */
constexpr std::size_t kSpacingSamples = 4000;

const float kNaNf = std::numeric_limits<float>::quiet_NaN ();

struct Candidate
{
  std::size_t tile = 0;
  std::size_t group = 0; // index into the groups vector
  int id = 0;            // the instance's id in its tile group
  bool complete = true;
  std::vector<std::uint64_t> rows;
  std::vector<Eigen::Vector3f> uvw; // per row, on the tile group's reference
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero ();
  Eigen::Vector3d box_min = Eigen::Vector3d::Zero (), box_max = Eigen::Vector3d::Zero (); // file frame
  bool owned = false;
  bool cut = false; // reaches the side of its tile where the tile was cut from a neighbour
  bool kept = false;
};

struct TileGroup
{
  std::size_t tile = 0;
  int id = 0;
  int reference = -1;               // candidate index of the reference instance
  std::vector<std::size_t> members; // candidate indices, all instances of the group
  std::vector<std::size_t> kept;    // the kept ones
  Eigen::Matrix3Xd columns;         // sampled reference points (model columns)
  SubspaceModel model;
  bool has_model = false;
  double diagonal = 0.0;
  double spacing = 0.0;
  Eigen::Matrix3Xd reference_points;                               // every finite point
  std::shared_ptr<pcl::KdTreeFLANN<pcl::PointXYZ>> reference_tree; // over them
};

struct TileInfo
{
  std::string name, file, rows_file;
  std::uint64_t num_points = 0;
  double core_min[2] = {0, 0}, core_max[2] = {0, 0};
  bool skipped = false;
  std::string skip_reason;
  double spacing = 0.0; // mean nearest-neighbour distance of the tile's points
  Eigen::Vector3d bounds_min = Eigen::Vector3d::Zero (), bounds_max = Eigen::Vector3d::Zero (); // of its points
  double detect_s = 0.0;
};

std::vector<double>
numbers (const nlohmann::ordered_json& v, std::size_t n, const std::string& path, const std::string& what)
{
  if (!v.is_array () || v.size () != n)
    throw InputError (path, what + " is not an array of " + std::to_string (n) + " numbers");
  std::vector<double> out;
  for (std::size_t i = 0; i < n; ++i)
    out.push_back (json::asNumber (v[i]));
  return out;
}

/** The points of a candidate whose u v w are nearest to each query position. */
Eigen::Matrix3Xd
correspondingPoints (const Candidate& c, const std::vector<Eigen::Vector3f>& xyz, const Eigen::Matrix3Xd& queries)
{
  pcl::PointCloud<pcl::PointXYZ>::Ptr uvw (new pcl::PointCloud<pcl::PointXYZ>);
  std::vector<std::size_t> index;
  for (std::size_t k = 0; k < c.rows.size (); ++k)
    if (c.uvw[k].allFinite ()) {
      uvw->push_back (pcl::PointXYZ (c.uvw[k].x (), c.uvw[k].y (), c.uvw[k].z ()));
      index.push_back (k);
    }
  Eigen::Matrix3Xd out (3, queries.cols ());
  if (uvw->empty ()) {
    out.setConstant (std::numeric_limits<double>::quiet_NaN ());
    return out;
  }
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
  tree.setInputCloud (uvw);
  pcl::Indices nn (1);
  std::vector<float> d2 (1);
  for (Eigen::Index j = 0; j < queries.cols (); ++j) {
    const pcl::PointXYZ q (static_cast<float> (queries (0, j)), static_cast<float> (queries (1, j)),
                           static_cast<float> (queries (2, j)));
    tree.nearestKSearch (q, 1, nn, d2);
    out.col (j) = xyz[c.rows[index[nn[0]]]].cast<double> ();
  }
  return out;
}

/** Rigid registration of a model's mean shape onto a point set (ICP, point to point,
  * Eigen::umeyama without scale), from four turns about `up` around the centroids.
  * tree is a kd-tree over target. The other turns are not tried once an RMS distance of
  * good_rms is reached. Returns, per mean-shape column, the matched point of the set. */
Eigen::Matrix3Xd
registerMean (const Eigen::Matrix3Xd& mean, const Eigen::Matrix3Xd& target, const pcl::KdTreeFLANN<pcl::PointXYZ>& tree,
              const Eigen::Vector3d& up, double good_rms, double& rms_out)
{
  const Eigen::Vector3d mc = mean.rowwise ().mean (), tc = target.rowwise ().mean ();
  pcl::Indices nn (1);
  std::vector<float> d2 (1);
  Eigen::Matrix3Xd best;
  double best_rms = std::numeric_limits<double>::infinity ();
  for (int turn = 0; turn < 4; ++turn) {
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity ();
    const Eigen::Matrix3d R = Eigen::AngleAxisd (0.5 * M_PI * turn, up).toRotationMatrix ();
    T.topLeftCorner<3, 3> () = R;
    T.topRightCorner<3, 1> () = tc - R * mc;
    Eigen::Matrix3Xd matched (3, mean.cols ());
    double rms = std::numeric_limits<double>::infinity ();
    for (int it = 0; it < kIcpIterations; ++it) {
      double sum = 0.0;
      for (Eigen::Index j = 0; j < mean.cols (); ++j) {
        const Eigen::Vector3d p = T.topLeftCorner<3, 3> () * mean.col (j) + T.topRightCorner<3, 1> ();
        tree.nearestKSearch (
            pcl::PointXYZ (static_cast<float> (p.x ()), static_cast<float> (p.y ()), static_cast<float> (p.z ())), 1,
            nn, d2);
        matched.col (j) = target.col (nn[0]);
        sum += (matched.col (j) - p).squaredNorm ();
      }
      const double now = std::sqrt (sum / static_cast<double> (mean.cols ()));
      const Eigen::Matrix4d next = Eigen::umeyama (mean, matched, false);
      const bool settled = std::abs (rms - now) <= 1e-4 * now;
      rms = now;
      T = next;
      if (settled)
        break;
    }
    if (rms < best_rms) {
      best_rms = rms;
      best = matched;
    }
    if (best_rms <= good_rms)
      break;
  }
  rms_out = best_rms;
  return best;
}

/** Mean distance of points to their nearest neighbour (the sampling's spacing), over
  * at most `samples` points spread evenly through the list. */
double
meanSpacing (const Eigen::Matrix3Xd& pts, std::size_t samples)
{
  if (pts.cols () < 2)
    return 0.0;
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud (new pcl::PointCloud<pcl::PointXYZ>);
  for (Eigen::Index k = 0; k < pts.cols (); ++k)
    cloud->push_back (pcl::PointXYZ (static_cast<float> (pts (0, k)), static_cast<float> (pts (1, k)),
                                     static_cast<float> (pts (2, k))));
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
  tree.setInputCloud (cloud);
  pcl::Indices nn (2);
  std::vector<float> d2 (2);
  double sum = 0.0;
  const std::size_t n = std::min (samples, cloud->size ());
  for (std::size_t s = 0; s < n; ++s) {
    tree.nearestKSearch ((*cloud)[s * cloud->size () / n], 2, nn, d2);
    sum += std::sqrt (d2[1]);
  }
  return sum / static_cast<double> (n);
}

} // namespace

int
main (int argc, char** argv)
{
  return tools::runTool ([&] {
    tools::ArgParser args (
        "pcl_subsym_merge", "TILEDIR -o OUTDIR [--max-mahalanobis D] [--min-iou F] [-v]",
        "Join the per-tile detections of a tiled scan (pcl_subsym_tile, then scripts/run_tiles.py) into one\n"
        "result for the whole scan: OUTDIR/report.json, labels.pcd (one row per input row, in input order)\n"
        "and labels.ply, as pcl_subsym_detect writes them. Each instance is kept from the tile whose core\n"
        "holds its centroid; one found twice (IoU >= --min-iou) is kept once; groups of different tiles whose\n"
        "shape spaces agree (the reference of one within Mahalanobis D of the other's subspace) become one\n"
        "group, with its model built again from all its instances. Every tile must be done (report.json or\n"
        "skipped.json in TILEDIR/results/NAME).");
    args.addOption ("-o,--output", "OUTDIR", "output directory (created)");
    args.addOption ("--max-mahalanobis", "D",
                    "largest Mahalanobis distance of one group's reference to another's "
                    "subspace for the two to be one group",
                    "3");
    args.addOption ("--min-iou", "F", "two kept instances sharing this fraction of their rows are one", "0.5");
    args.addFlag ("-v,--verbose", "progress on stderr");
    args.setPositionals ("TILEDIR", 1, 1);
    if (!args.parse (argc, argv))
      return 0;
    if (!args.has ("output"))
      throw tools::UsageError ("missing -o OUTDIR");
    const std::string tiledir = args.positionals ()[0];
    const std::string outdir = args.get ("output");
    const bool verbose = args.has ("verbose");
    const double max_d = args.getDouble ("max-mahalanobis", 3.0);
    const double min_iou = args.getDouble ("min-iou", 0.5);
    if (!(max_d > 0.0))
      throw tools::UsageError ("--max-mahalanobis: a positive number");
    if (!(min_iou > 0.0 && min_iou <= 1.0))
      throw tools::UsageError ("--min-iou: a fraction in (0, 1]");
    pcl::console::TicToc clock;
    clock.tic ();

    // ---------------------------------------------------------------- the manifest
    const std::string manifest_path = tiledir + "/manifest.json";
    if (!fs::is_directory (tiledir))
      throw InputError (tiledir, "no such directory (a pcl_subsym_tile output directory)");
    tools::checkInputFile (manifest_path, tools::kMaxSmallInputBytes * 16, "a tile manifest");
    if (!fs::exists (manifest_path))
      throw InputError (manifest_path, "missing (TILEDIR is not a finished pcl_subsym_tile output)");
    const nlohmann::ordered_json manifest = json::parseFile (manifest_path);
    const nlohmann::ordered_json* fmt = json::find (manifest, "format");
    if (!fmt || json::asString (*fmt) != "pcl_subsym_tiles")
      throw InputError (manifest_path, "not a pcl_subsym_tile manifest (no \"format\": \"pcl_subsym_tiles\")");
    const long long announced_rows = json::asInt (json::at (manifest, "num_points"));
    if (announced_rows < 0 || announced_rows > (1LL << 32) - 1)
      throw InputError (manifest_path, "\"num_points\" " + std::to_string (announced_rows) +
                                           " is not a row count a labels.pcd can hold (0 to 2^32 - 1)");
    const std::uint64_t num_rows = static_cast<std::uint64_t> (announced_rows);
    const std::vector<double> axes = numbers (json::at (manifest, "axes"), 2, manifest_path, "\"axes\"");
    const int ax0 = static_cast<int> (axes[0]), ax1 = static_cast<int> (axes[1]);
    if (ax0 < 0 || ax0 > 2 || ax1 < 0 || ax1 > 2 || ax0 == ax1)
      throw InputError (manifest_path, "\"axes\" must name two different axes 0..2");
    // Positions are kept relative to the scan's lower bound (in double, then float), so
    // that georeferenced coordinates (10^5–10^7) keep the spacing's precision in every
    // registration and test; outputs add it back.
    const std::vector<double> lower = numbers (json::at (manifest, "bounds_min"), 3, manifest_path, "\"bounds_min\"");
    const Eigen::Vector3d origin (std::floor (lower[0]), std::floor (lower[1]), std::floor (lower[2]));
    if (!origin.allFinite ())
      throw InputError (manifest_path, "\"bounds_min\" is not finite");
    const std::vector<double> upper = numbers (json::at (manifest, "bounds_max"), 3, manifest_path, "\"bounds_max\"");
    const Eigen::Vector3d scan_min (lower[0], lower[1], lower[2]), scan_max (upper[0], upper[1], upper[2]);
    Eigen::Vector3d up = Eigen::Vector3d::Zero ();
    up[3 - ax0 - ax1] = 1.0;
    const nlohmann::ordered_json& jtiles = json::at (manifest, "tiles");
    if (!jtiles.is_array ())
      throw InputError (manifest_path, "\"tiles\" is not an array");
    std::vector<TileInfo> tiles;
    std::vector<std::string> missing;
    for (std::size_t t = 0; t < jtiles.size (); ++t) {
      const nlohmann::ordered_json& jt = jtiles[t];
      TileInfo info;
      info.name = json::asString (json::at (jt, "name"));
      info.file = json::asString (json::at (jt, "file"));
      info.rows_file = json::asString (json::at (jt, "rows_file"));
      if (info.name.find ('/') != std::string::npos || info.file.find ('/') != std::string::npos ||
          info.rows_file.find ('/') != std::string::npos)
        throw InputError (manifest_path, "tile " + info.name + ": names must be plain file names");
      const long long tile_rows = json::asInt (json::at (jt, "num_points"));
      if (tile_rows < 0 || static_cast<std::uint64_t> (tile_rows) > num_rows)
        throw InputError (manifest_path, "tile " + info.name + ": \"num_points\" " + std::to_string (tile_rows) +
                                             " is not between 0 and the input's " + std::to_string (num_rows));
      info.num_points = static_cast<std::uint64_t> (tile_rows);
      const std::vector<double> lo = numbers (json::at (jt, "core_min"), 2, manifest_path, "\"core_min\"");
      const std::vector<double> hi = numbers (json::at (jt, "core_max"), 2, manifest_path, "\"core_max\"");
      info.core_min[0] = lo[0], info.core_min[1] = lo[1], info.core_max[0] = hi[0], info.core_max[1] = hi[1];
      const std::vector<double> blo = numbers (json::at (jt, "bounds_min"), 3, manifest_path, "\"bounds_min\"");
      const std::vector<double> bhi = numbers (json::at (jt, "bounds_max"), 3, manifest_path, "\"bounds_max\"");
      info.bounds_min = Eigen::Vector3d (blo[0], blo[1], blo[2]);
      info.bounds_max = Eigen::Vector3d (bhi[0], bhi[1], bhi[2]);
      const std::string result = tiledir + "/results/" + info.name;
      if (fs::is_regular_file (result + "/report.json")) {
      }
      else if (fs::is_regular_file (result + "/skipped.json")) {
        info.skipped = true;
        const nlohmann::ordered_json s = json::parseFile (result + "/skipped.json");
        if (const nlohmann::ordered_json* e = json::find (s, "error"))
          info.skip_reason = json::asString (*e);
      }
      else
        missing.push_back (info.name);
      tiles.push_back (info);
    }
    if (!missing.empty ()) {
      std::string list;
      for (std::size_t k = 0; k < std::min<std::size_t> (missing.size (), 5); ++k)
        list += (k ? ", " : "") + missing[k];
      if (missing.size () > 5)
        list += ", …";
      throw InputError (tiledir, std::to_string (missing.size ()) + " of " + std::to_string (tiles.size ()) +
                                     " tiles have no result (" + list + "): run scripts/run_tiles.py " + tiledir +
                                     " first");
    }

    OutputFiles out;
    out.makeDirectory (outdir);
    out.path (outdir + "/labels.pcd");
    out.path (outdir + "/labels.ply");
    out.path (outdir + "/report.json", true);

    // ---------------------------------------------------------------- tiles
    std::vector<Eigen::Vector3f> xyz (num_rows, Eigen::Vector3f::Constant (kNaNf));
    std::vector<Candidate> cands;
    std::vector<TileGroup> groups;
    nlohmann::ordered_json parameters = nlohmann::ordered_json::object ();
    bool have_parameters = false;
    double detect_total = 0.0;
    for (std::size_t t = 0; t < tiles.size (); ++t) {
      TileInfo& info = tiles[t];
      const std::string rows_path = tiledir + "/" + info.rows_file;
      std::vector<std::uint64_t> rows (info.num_points);
      {
        std::ifstream f (rows_path, std::ios::binary);
        if (!f)
          throw InputError (rows_path, "cannot open the file for reading");
        f.read (reinterpret_cast<char*> (rows.data ()), static_cast<std::streamsize> (rows.size () * 8));
        if (!f || f.peek () != std::ifstream::traits_type::eof ())
          throw InputError (rows_path, "does not hold " + std::to_string (info.num_points) +
                                           " rows (the manifest's count for the tile)");
        for (std::uint64_t r : rows)
          if (r >= num_rows)
            throw InputError (rows_path,
                              "row " + std::to_string (r) + " beyond the input's " + std::to_string (num_rows));
      }
      {
        PointRecordStream stream (tiledir + "/" + info.file);
        Eigen::Vector3d p;
        std::string_view record;
        std::size_t k = 0;
        while (stream.next (p, record)) {
          if (k >= rows.size ())
            throw InputError (tiledir + "/" + info.file, "holds more points than its rows file");
          xyz[rows[k++]] = (p - origin).cast<float> ();
        }
        if (k != rows.size ())
          throw InputError (tiledir + "/" + info.file, "holds fewer points than its rows file");
      }
      {
        Eigen::Matrix3Xd pts (3, static_cast<Eigen::Index> (rows.size ()));
        Eigen::Index n = 0;
        for (std::uint64_t r : rows)
          if (xyz[r].allFinite ())
            pts.col (n++) = xyz[r].cast<double> ();
        pts.conservativeResize (3, n);
        info.spacing = meanSpacing (pts, kSpacingSamples);
      }
      if (info.skipped)
        continue;
      const std::string result = tiledir + "/results/" + info.name;
      const tools::DetectionFiles files = tools::loadDetectionFiles (result, rows.size (), tiledir + "/" + info.file);
      const nlohmann::ordered_json& report = files.report;
      if (!have_parameters) {
        if (const nlohmann::ordered_json* p = json::find (report, "parameters"))
          parameters = *p;
        have_parameters = true;
      }
      if (const nlohmann::ordered_json* tm = json::find (report, "timings_s"))
        if (const nlohmann::ordered_json* tot = json::find (*tm, "total"))
          info.detect_s = json::asNumber (*tot);
      detect_total += info.detect_s;
      // Instances by label, their rows and u v w.
      std::map<std::uint32_t, std::size_t> by_label;
      const nlohmann::ordered_json& jgroups = json::array (json::at (report, "groups"));
      for (std::size_t g = 0; g < jgroups.size (); ++g) {
        const nlohmann::ordered_json& jg = jgroups[g];
        TileGroup tg;
        tg.tile = t;
        tg.id = static_cast<int> (json::asInt (json::at (jg, "id")));
        const int reference = static_cast<int> (json::asInt (json::at (jg, "reference_instance")));
        const nlohmann::ordered_json& insts = json::array (json::at (jg, "instances"));
        for (std::size_t i = 0; i < insts.size (); ++i) {
          Candidate c;
          c.tile = t;
          c.group = groups.size ();
          c.id = static_cast<int> (json::asInt (json::at (insts[i], "id")));
          if (const nlohmann::ordered_json* cp = json::find (insts[i], "complete"))
            c.complete = json::asBool (*cp);
          const std::uint32_t label = static_cast<std::uint32_t> (json::asUnsigned (json::at (insts[i], "label")));
          by_label[label] = cands.size ();
          if (c.id == reference)
            tg.reference = static_cast<int> (cands.size ());
          tg.members.push_back (cands.size ());
          cands.push_back (std::move (c));
        }
        groups.push_back (std::move (tg));
      }
      for (std::size_t k = 0; k < rows.size (); ++k) {
        const PointInstanceLabel& l = files.labels[k];
        if (l.label == 0)
          continue;
        const auto it = by_label.find (l.label);
        if (it == by_label.end ())
          continue;
        Candidate& c = cands[it->second];
        c.rows.push_back (rows[k]);
        c.uvw.push_back ((Eigen::Vector3d (l.u, l.v, l.w) - origin).cast<float> ());
      }
    }
    if (verbose)
      std::cerr << "read " << tiles.size () << " tiles: " << cands.size () << " instances in " << groups.size ()
                << " groups (" << clock.toc () / 1000.0 << " s)\n";

    // ---------------------------------------------------------------- 1. instances
    for (Candidate& c : cands) {
      Eigen::Vector3d sum = Eigen::Vector3d::Zero ();
      std::size_t n = 0;
      for (std::uint64_t r : c.rows)
        if (xyz[r].allFinite ()) {
          sum += xyz[r].cast<double> ();
          ++n;
        }
      c.centroid = n ? Eigen::Vector3d (sum / static_cast<double> (n)) : Eigen::Vector3d::Zero ();
      const TileInfo& info = tiles[c.tile];
      c.box_min = Eigen::Vector3d::Constant (std::numeric_limits<double>::infinity ());
      c.box_max = -c.box_min;
      for (std::uint64_t r : c.rows)
        if (xyz[r].allFinite ()) {
          const Eigen::Vector3d p = xyz[r].cast<double> () + origin;
          c.box_min = c.box_min.cwiseMin (p);
          c.box_max = c.box_max.cwiseMax (p);
        }
      // Cut: within two spacings of a side of the tile's points that is not the scan's.
      const double margin = 2.0 * info.spacing;
      for (const int a : {ax0, ax1}) {
        const bool inner_lo = info.bounds_min[a] > scan_min[a] + margin,
                   inner_hi = info.bounds_max[a] < scan_max[a] - margin;
        c.cut = c.cut || (inner_lo && c.box_min[a] < info.bounds_min[a] + margin) ||
                (inner_hi && c.box_max[a] > info.bounds_max[a] - margin);
      }
      const double u = c.centroid[ax0] + origin[ax0], v = c.centroid[ax1] + origin[ax1];
      c.owned = n > 0 && u >= info.core_min[0] && u < info.core_max[0] && v >= info.core_min[1] && v < info.core_max[1];
    }
    // The owned instances first, largest first; then those outside their tile's core
    // that are whole in it (not cut at its side): an instance whose centroid is on the
    // line between two cores may be found by one tile only, the one that does not own it.
    // Such a one is kept unless it shares a tenth of its rows with a kept one (then it is
    // a copy of it).
    std::vector<std::size_t> order, spare;
    for (std::size_t k = 0; k < cands.size (); ++k)
      if (cands[k].owned)
        order.push_back (k);
      else if (!cands[k].cut && !cands[k].rows.empty ())
        spare.push_back (k);
    const auto larger = [&] (std::size_t a, std::size_t b) { return cands[a].rows.size () > cands[b].rows.size (); };
    std::stable_sort (order.begin (), order.end (), larger);
    std::stable_sort (spare.begin (), spare.end (), larger);
    const std::size_t owned = order.size ();
    order.insert (order.end (), spare.begin (), spare.end ());
    std::vector<std::int64_t> owner (num_rows, -1); // kept candidate per row
    std::size_t duplicates = 0;
    for (std::size_t k : order) {
      Candidate& c = cands[k];
      std::map<std::int64_t, std::size_t> shared;
      for (std::uint64_t r : c.rows)
        if (owner[r] >= 0)
          ++shared[owner[r]];
      bool duplicate = false;
      std::size_t taken = 0;
      for (const auto& [other, n] : shared) {
        const double uni = static_cast<double> (c.rows.size () + cands[other].rows.size () - n);
        if (static_cast<double> (n) / uni >= min_iou)
          duplicate = true;
        taken += n;
      }
      if (!c.owned && static_cast<double> (taken) >= kSpareOverlap * static_cast<double> (c.rows.size ()))
        duplicate = true;
      if (duplicate) {
        ++duplicates;
        continue;
      }
      c.kept = true;
      groups[c.group].kept.push_back (k);
      for (std::uint64_t r : c.rows)
        if (owner[r] < 0)
          owner[r] = static_cast<std::int64_t> (k);
    }
    std::size_t kept = 0, kept_spare = 0;
    for (const Candidate& c : cands)
      kept_spare += c.kept && !c.owned;
    for (const Candidate& c : cands)
      kept += c.kept;

    // ---------------------------------------------------------------- 2. group models
    for (TileGroup& g : groups) {
      if (g.reference < 0 || g.members.size () < 2)
        continue;
      const Candidate& ref = cands[g.reference];
      Eigen::Matrix3Xd pts (3, ref.rows.size ());
      Eigen::Index n = 0;
      for (std::uint64_t r : ref.rows)
        if (xyz[r].allFinite ())
          pts.col (n++) = xyz[r].cast<double> ();
      pts.conservativeResize (3, n);
      if (n < 8)
        continue;
      {
        pcl::PointCloud<pcl::PointXYZ>::Ptr cloud (new pcl::PointCloud<pcl::PointXYZ>);
        for (Eigen::Index k = 0; k < n; ++k)
          cloud->push_back (pcl::PointXYZ (static_cast<float> (pts (0, k)), static_cast<float> (pts (1, k)),
                                           static_cast<float> (pts (2, k))));
        g.reference_tree = std::make_shared<pcl::KdTreeFLANN<pcl::PointXYZ>> ();
        g.reference_tree->setInputCloud (cloud);
        g.reference_points = pts;
      }
      const std::size_t m = std::min<std::size_t> (kModelColumns, static_cast<std::size_t> (n));
      g.columns.resize (3, static_cast<Eigen::Index> (m));
      for (std::size_t j = 0; j < m; ++j)
        g.columns.col (j) = pts.col (static_cast<Eigen::Index> (j * static_cast<std::size_t> (n) / m));
      g.diagonal = (pts.rowwise ().maxCoeff () - pts.rowwise ().minCoeff ()).norm ();
      g.spacing = tiles[g.tile].spacing;
      SubspaceModel::ShapeList shapes;
      // Whole instances only: a copy cut at the tile's side would fold its missing part
      // onto the cut and widen the model's variation.
      for (std::size_t k : g.members)
        if (k == static_cast<std::size_t> (g.reference))
          shapes.push_back (g.columns);
        else if (cands[k].complete && (cands[k].owned || !cands[k].cut))
          shapes.push_back (correspondingPoints (cands[k], xyz, g.columns));
      shapes.erase (
          std::remove_if (shapes.begin (), shapes.end (), [] (const Eigen::Matrix3Xd& s) { return !s.allFinite (); }),
          shapes.end ());
      g.model.setSigma (std::sqrt (static_cast<double> (m)) * std::max (g.spacing, 1e-12));
      // Every mode the instances show, not only those of 10 % of the largest: the test is
      // whether another reference lies in this group's variation, and a tile of a few
      // windows can put one of the family's two latent directions under 10 % (the merged
      // group's model below keeps the paper's rule).
      g.has_model = shapes.size () >= 2 && g.model.build (shapes);
    }

    if (verbose)
      std::cerr << "kept " << kept << " instances; group models built (" << clock.toc () / 1000.0 << " s)\n";

    // ---------------------------------------------------------------- same shape space?
    // Groups in order of their kept instances (most first) join the set whose base (its
    // first, largest group) they agree with best, or start a set of their own; so every
    // group is tested against the group it will be mapped onto.
    const std::size_t G = groups.size ();
    std::size_t comparisons = 0, joined = 0;
    // D of a's reference against b's model, and the points of a's reference matched to
    // b's mean-shape columns.
    const auto distance = [&] (const TileGroup& a, const TileGroup& b, Eigen::Matrix3Xd* matched) {
      double rms = 0.0;
      Eigen::Matrix3Xd y =
          registerMean (b.model.getMean (), a.reference_points, *a.reference_tree, up, 2.0 * a.spacing, rms);
      // Then the subspace registration (Eq. 2, point to point): the model's shape
      // b0 + Bβ placed by T is matched to its nearest points of a's reference, and β and
      // T are fitted to them again, so the matches follow the shape's variation (a wider
      // window) and not only its pose.
      SubspaceModel::Projection fit = b.model.project (y);
      pcl::Indices nn (1);
      std::vector<float> d2 (1);
      for (int it = 0; it < kSubspaceIterations; ++it) {
        const Eigen::Matrix3Xd shape = b.model.reconstruct (fit.coefficients, fit.transformation);
        if (shape.cols () != y.cols ())
          break;
        Eigen::Matrix3Xd next (3, y.cols ());
        for (Eigen::Index j = 0; j < shape.cols (); ++j) {
          a.reference_tree->nearestKSearch (pcl::PointXYZ (static_cast<float> (shape (0, j)),
                                                           static_cast<float> (shape (1, j)),
                                                           static_cast<float> (shape (2, j))),
                                            1, nn, d2);
          next.col (j) = a.reference_points.col (nn[0]);
        }
        const bool same = next == y;
        y = next;
        fit = b.model.project (y);
        if (same)
          break;
      }
      if (matched)
        *matched = y;
      // Distance to the subspace (its affine span), in σ: how far the best shape of b's
      // space is from a's reference. Where along the span it lies (the coefficients) is
      // not asked: a tile sees only part of a family's variation, and a window wider than
      // any of b's few is still of b's space.
      return fit.mahalanobis;
    };
    std::vector<std::size_t> by_size;
    for (std::size_t g = 0; g < G; ++g)
      if (!groups[g].kept.empty ())
        by_size.push_back (g);
    std::stable_sort (by_size.begin (), by_size.end (),
                      [&] (std::size_t a, std::size_t b) { return groups[a].kept.size () > groups[b].kept.size (); });
    std::vector<std::vector<std::size_t>> sets;      // first = base
    std::map<std::size_t, Eigen::Matrix3Xd> to_base; // a member's reference matched to its base's columns
    for (std::size_t g : by_size) {
      const TileGroup& ga = groups[g];
      std::size_t best = sets.size ();
      double best_d = std::numeric_limits<double>::infinity ();
      Eigen::Matrix3Xd best_y;
      for (std::size_t k = 0; k < sets.size () && ga.has_model; ++k) {
        const TileGroup& gb = groups[sets[k].front ()];
        if (!gb.has_model || gb.tile == ga.tile)
          continue;
        const double ratio =
            std::max (ga.diagonal, gb.diagonal) / std::max (1e-12, std::min (ga.diagonal, gb.diagonal));
        if (ratio > kMaxSizeRatio)
          continue;
        ++comparisons;
        // Both ways: a part of a shape (a fragment group) registers onto the whole with a
        // small residual, but the whole does not project onto the part's space.
        Eigen::Matrix3Xd y;
        const double d_ab = distance (ga, gb, &y), d_ba = distance (gb, ga, nullptr);
        const double d = std::max (d_ab, d_ba);
        if (verbose)
          std::cerr << "  " << tiles[ga.tile].name << "/" << ga.id << " against " << tiles[gb.tile].name << "/" << gb.id
                    << ": D = " << d_ab << " and " << d_ba << "\n";
        if (d <= max_d && d < best_d) {
          best = k;
          best_d = d;
          best_y = y;
        }
      }
      if (best == sets.size ())
        sets.push_back ({g});
      else {
        sets[best].push_back (g);
        to_base[g] = best_y;
        ++joined;
      }
    }
    if (verbose)
      std::cerr << comparisons << " group pairs compared, " << joined << " joined (" << clock.toc () / 1000.0
                << " s)\n";

    // A window in the overlap of two tiles is found in both, and its rows carry u v w on
    // both groups' references: exact correspondences between the two references, which
    // the registration above only estimates (and on flat parts, where nearest points
    // slide, poorly). Where such shared rows reach every base column within two
    // spacings, they replace the registration's match.
    std::size_t carried_by_shared = 0;
    for (const std::vector<std::size_t>& members : sets)
      for (std::size_t mi = 1; mi < members.size (); ++mi) {
        const std::size_t g = members[mi], base = members.front ();
        const TileGroup& B = groups[base];
        if (B.columns.cols () == 0)
          continue;
        std::map<std::uint64_t, Eigen::Vector3f> on_base;
        for (std::size_t k : groups[base].members)
          for (std::size_t q = 0; q < cands[k].rows.size (); ++q)
            if (cands[k].uvw[q].allFinite ())
              on_base[cands[k].rows[q]] = cands[k].uvw[q];
        pcl::PointCloud<pcl::PointXYZ>::Ptr ub (new pcl::PointCloud<pcl::PointXYZ>);
        std::vector<Eigen::Vector3f> ug;
        for (std::size_t k : groups[g].members)
          for (std::size_t q = 0; q < cands[k].rows.size (); ++q) {
            const auto it = on_base.find (cands[k].rows[q]);
            if (it == on_base.end () || !cands[k].uvw[q].allFinite ())
              continue;
            ub->push_back (pcl::PointXYZ (it->second.x (), it->second.y (), it->second.z ()));
            ug.push_back (cands[k].uvw[q]);
          }
        if (ub->size () < static_cast<std::size_t> (B.columns.cols ()))
          continue;
        pcl::KdTreeFLANN<pcl::PointXYZ> tree;
        tree.setInputCloud (ub);
        const double tolerance2 = 4.0 * B.spacing * B.spacing;
        Eigen::Matrix3Xd matched (3, B.columns.cols ());
        bool all = true;
        pcl::Indices nn (1);
        std::vector<float> d2 (1);
        for (Eigen::Index j = 0; j < B.columns.cols () && all; ++j) {
          const Eigen::Vector3d c = B.columns.col (j);
          all = tree.nearestKSearch (pcl::PointXYZ (static_cast<float> (c.x ()), static_cast<float> (c.y ()),
                                                    static_cast<float> (c.z ())),
                                     1, nn, d2) == 1 &&
                d2[0] <= tolerance2;
          if (all)
            matched.col (j) = ug[nn[0]].cast<double> ();
        }
        if (all) {
          to_base[g] = matched;
          ++carried_by_shared;
        }
      }
    if (verbose && joined)
      std::cerr << carried_by_shared << " of " << joined << " joined groups carried onto their base by instances both found\n";

    // ---------------------------------------------------------------- 3. merged groups
    pcl::PointCloud<PointInstanceLabel> labels;
    labels.resize (num_rows);
    for (std::uint64_t r = 0; r < num_rows; ++r) {
      PointInstanceLabel& l = labels[r];
      const Eigen::Vector3d p = xyz[r].cast<double> () + origin;
      l.x = static_cast<float> (p.x ());
      l.y = static_cast<float> (p.y ());
      l.z = static_cast<float> (p.z ());
      l.label = 0;
      l.group = -1;
      l.u = l.v = l.w = kNaNf;
    }
    labels.width = static_cast<std::uint32_t> (num_rows);
    labels.height = 1;
    labels.is_dense = false;

    int min_complete = kDefaultMinComplete;
    if (const nlohmann::ordered_json* m = json::find (parameters, "matching"))
      if (const nlohmann::ordered_json* v = json::find (*m, "min_complete_instances"))
        min_complete = static_cast<int> (json::asInt (*v));
    std::size_t small_groups = 0;
    nlohmann::ordered_json jgroups = nlohmann::ordered_json::array ();
    std::uint32_t next_label = 1;
    int next_group = 0;
    for (const std::vector<std::size_t>& members : sets) {
      // The base is the set's first (largest) group. A member's to_base is its
      // reference's points matched to the base's mean-shape columns; the base reference's
      // own shape in those columns is B.columns (the model's columns are its samples).
      const std::size_t base = members.front ();
      const TileGroup& B = groups[base];
      std::vector<std::size_t> all; // kept candidates of the merged group
      int complete = 0;
      for (std::size_t g : members)
        for (std::size_t k : groups[g].kept) {
          all.push_back (k);
          complete += cands[k].complete;
        }
      // The detection's own rule: a group needs min_complete_instances complete
      // instances. A tile group most of whose instances were other tiles' to keep (its
      // copies in the margins) can fall below it; what is left is not a group.
      if (complete < min_complete) {
        ++small_groups;
        continue;
      }
      const int gid = next_group++;
      // The instance shapes in the base's columns, for the merged model.
      SubspaceModel::ShapeList shapes;
      std::vector<std::size_t> shaped;
      for (std::size_t k : all) {
        const Candidate& c = cands[k];
        Eigen::Matrix3Xd s;
        if (c.group == base)
          s = static_cast<int> (k) == B.reference ? B.columns : correspondingPoints (c, xyz, B.columns);
        else if (to_base.count (c.group))
          s = correspondingPoints (c, xyz, to_base[c.group]);
        if (s.size () && s.allFinite ()) {
          shapes.push_back (s);
          shaped.push_back (k);
        }
      }
      SubspaceModel model;
      if (B.has_model)
        model.setSigma (std::sqrt (static_cast<double> (B.columns.cols ())) * std::max (B.spacing, 1e-12));
      const bool built = shapes.size () >= 2 && model.build (shapes);

      // The reference: the base's own when it was kept, else its largest kept instance.
      std::size_t reference = B.kept.front ();
      for (std::size_t k : B.kept)
        if (static_cast<int> (k) == B.reference)
          reference = k;
      nlohmann::ordered_json jg = nlohmann::ordered_json::object ();
      jg["id"] = gid;
      jg["dimension"] = built ? model.getDimension () : 0;
      const Eigen::VectorXd ev = built ? model.getEigenvalues () : Eigen::VectorXd ();
      jg["eigenvalues"] = std::vector<double> (ev.data (), ev.data () + ev.size ());
      nlohmann::ordered_json from = nlohmann::ordered_json::array ();
      for (std::size_t g : members) {
        nlohmann::ordered_json f = nlohmann::ordered_json::object ();
        f["tile"] = tiles[groups[g].tile].name;
        f["group"] = groups[g].id;
        f["kept_instances"] = groups[g].kept.size ();
        from.push_back (f);
      }
      jg["merged_from"] = from;
      nlohmann::ordered_json insts = nlohmann::ordered_json::array ();
      // Reference first, so that it has id 0 as in a single detection.
      // The merged reference's points at the base's samples: the samples themselves when
      // the base's reference is kept, else the corresponding points of the new reference.
      const bool base_reference_kept = static_cast<int> (reference) == B.reference;
      const Eigen::Matrix3Xd target_columns =
          base_reference_kept ? B.columns : correspondingPoints (cands[reference], xyz, B.columns);
      std::vector<std::size_t> ordered{reference};
      for (std::size_t k : all)
        if (k != reference)
          ordered.push_back (k);
      int next_id = 0;
      for (std::size_t k : ordered) {
        const Candidate& c = cands[k];
        const std::uint32_t label = next_label++;
        const int id = next_id++;
        if (k == reference)
          jg["reference_instance"] = id;
        // u v w onto the merged group's reference: a point whose u v w is on its own
        // group's reference moves by the displacement of the nearest sample, from that
        // reference's samples (src) to the merged reference's (target_columns).
        const Eigen::Matrix3Xd* src = nullptr;
        if (c.group == base)
          src = base_reference_kept ? nullptr : &B.columns;
        else if (to_base.count (c.group))
          src = &to_base[c.group];
        const bool moved =
            src && src->cols () > 0 && src->cols () == target_columns.cols () && target_columns.allFinite ();
        pcl::KdTreeFLANN<pcl::PointXYZ> tree;
        if (moved) {
          pcl::PointCloud<pcl::PointXYZ>::Ptr ys (new pcl::PointCloud<pcl::PointXYZ>);
          for (Eigen::Index j = 0; j < src->cols (); ++j)
            ys->push_back (pcl::PointXYZ (static_cast<float> ((*src) (0, j)), static_cast<float> ((*src) (1, j)),
                                          static_cast<float> ((*src) (2, j))));
          tree.setInputCloud (ys);
        }
        pcl::Indices nn (kDisplacementNeighbours);
        std::vector<float> d2 (kDisplacementNeighbours);
        std::size_t labelled = 0;
        for (std::size_t q = 0; q < c.rows.size (); ++q) {
          const std::uint64_t r = c.rows[q];
          if (owner[r] != static_cast<std::int64_t> (k))
            continue;
          PointInstanceLabel& l = labels[r];
          l.label = label;
          l.group = gid;
          Eigen::Vector3f u = c.uvw[q];
          if (k == reference)
            u = xyz[r]; // the reference's own position
          else if (!moved && !(c.group == base && base_reference_kept))
            u = Eigen::Vector3f::Constant (kNaNf); // no map onto the merged reference
          else if (moved && u.allFinite ()) {
            const int k_found =
                tree.nearestKSearch (pcl::PointXYZ (u.x (), u.y (), u.z ()), kDisplacementNeighbours, nn, d2);
            Eigen::Vector3d shift = Eigen::Vector3d::Zero ();
            double weights = 0.0;
            for (int j = 0; j < k_found; ++j) {
              const double wgt = 1.0 / (d2[j] + 1e-12 * (1.0 + B.diagonal * B.diagonal));
              shift += wgt * (target_columns.col (nn[j]) - src->col (nn[j]));
              weights += wgt;
            }
            if (weights > 0.0)
              u += (shift / weights).cast<float> ();
          }
          const Eigen::Vector3d uw = u.cast<double> () + origin;
          l.u = static_cast<float> (uw.x ());
          l.v = static_cast<float> (uw.y ());
          l.w = static_cast<float> (uw.z ());
          ++labelled;
        }
        nlohmann::ordered_json ji = nlohmann::ordered_json::object ();
        ji["id"] = id;
        ji["label"] = label;
        ji["num_points"] = labelled;
        const auto at = std::find (shaped.begin (), shaped.end (), k);
        if (built && at != shaped.end ()) {
          const std::size_t e = static_cast<std::size_t> (at - shaped.begin ());
          ji["transform"] = tools::matrixJson (model.getExampleTransforms ()[e], Eigen::Vector3d::Zero ());
          const Eigen::VectorXd beta = model.getExampleCoefficients ().col (static_cast<Eigen::Index> (e));
          ji["coefficients"] = std::vector<double> (beta.data (), beta.data () + beta.size ());
          ji["mahalanobis"] = model.project (shapes[e]).mahalanobis;
        }
        else {
          ji["transform"] = tools::matrixJson (Eigen::Matrix4d::Identity (), Eigen::Vector3d::Zero ());
          ji["coefficients"] = nlohmann::ordered_json::array ();
          ji["mahalanobis"] = 0.0;
        }
        ji["complete"] = c.complete;
        ji["tile"] = tiles[c.tile].name;
        insts.push_back (ji);
      }
      jg["instances"] = insts;
      jgroups.push_back (jg);
    }

    // ---------------------------------------------------------------- outputs
    nlohmann::ordered_json report = nlohmann::ordered_json::object ();
    report["input"] = json::asString (json::at (manifest, "input"));
    report["num_points"] = num_rows;
    report["mode"] = "tiled";
    report["parameters"] = parameters;
    nlohmann::ordered_json jm = nlohmann::ordered_json::object ();
    std::size_t skipped = 0;
    for (const TileInfo& info : tiles)
      skipped += info.skipped;
    jm["tiles"] = tiles.size ();
    jm["tiles_skipped"] = skipped;
    jm["tile_instances"] = cands.size ();
    jm["owned_instances"] = owned;
    jm["kept_from_outside_the_core"] = kept_spare;
    jm["duplicates_dropped"] = duplicates;
    std::size_t output_instances = 0;
    for (std::size_t g = 0; g < jgroups.size (); ++g)
      output_instances += jgroups[g]["instances"].size ();
    jm["kept_instances"] = kept;
    jm["instances"] = output_instances;
    jm["tile_groups"] = G;
    jm["group_comparisons"] = comparisons;
    jm["groups_below_min_complete"] = small_groups;
    jm["groups"] = jgroups.size ();
    jm["max_mahalanobis"] = max_d;
    jm["min_iou"] = min_iou;
    report["merge"] = jm;
    report["groups"] = jgroups;
    nlohmann::ordered_json timings = nlohmann::ordered_json::object ();
    timings["tiles_detect"] = detect_total;
    timings["merge"] = clock.toc () / 1000.0;
    timings["total"] = detect_total + clock.toc () / 1000.0;
    report["timings_s"] = timings;

    const std::uintmax_t bytes = labels.size () * sizeof (PointInstanceLabel) + 4096;
    out.write (
        outdir + "/labels.pcd", [&] (const std::string& tmp) { return pcl::io::savePCDFileBinary (tmp, labels) >= 0; },
        bytes);
    out.write (
        outdir + "/labels.ply", [&] (const std::string& tmp) { return tools::saveLabelsPly (labels, tmp); }, bytes);
    out.writeText (outdir + "/report.json", json::dump (report, 2) + "\n");
    out.commit ();

    std::cout << "pcl_subsym_merge: " << tiledir << ": " << tiles.size () << " tiles (" << skipped << " skipped), "
              << cands.size () << " tile instances -> " << output_instances << " instances (" << cands.size () - owned
              << " outside their tile's core, " << duplicates << " duplicates), " << G << " tile groups -> "
              << jgroups.size () << " groups (" << small_groups << " below " << min_complete
              << " complete instances dropped); " << std::fixed << std::setprecision (2) << clock.toc () / 1000.0
              << " s\n";
    if (jgroups.size () == 0)
      std::cout << "no symmetry groups found\n";
    return 0;
  });
}
