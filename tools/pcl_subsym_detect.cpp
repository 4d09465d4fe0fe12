/*
 * pcl_subsym_detect INPUT -o OUTDIR [--config F] [--seeds SEEDS.txt] [--poisson] [-v]
 *
 * The main job: find the subspace symmetries of a scan and write report.json,
 * labels.pcd and labels.ply (SPEC.md). It runs loading and checking, the feature stages
 * (signed curvature, creases, feature graph), the randomized graph matching, the discrete
 * subspace model of every group (Procrustes + PCA of the complete matches' arc-length
 * samples) and the discrete refinement of the partial matches (Eq. 2 against the crease
 * points, Mahalanobis test), and reports every group with its instances' transforms,
 * coefficients and Mahalanobis distances.
 *
 * Then the dense stages (§4.2): each instance's region (the points its matched crease
 * pattern encloses), the thin-plate warp of the reference region onto every other
 * instance, and the dense subspace model; labels.pcd gives every region point its
 * instance and, as u v w, the reference point it corresponds to.
 */
#include "tool_common.h"

#include <pcl_subsym/io/graph_io.h>
#include <pcl_subsym/io/input_error.h>
#include <pcl_subsym/io/json.h>
#include <pcl_subsym/io/seeds_io.h>
#include <pcl_subsym/pipeline/pipeline.h>
#include <pcl_subsym/point_types.h>
#include <pcl_subsym/surface/poisson_resampling.h>

#include <pcl/console/time.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>

#include <cmath>
#include <cstdint>
#include <iostream>

using namespace pcl_subsym;

namespace
{

/** Neighbours of the noise estimate's plane fits: with noise near the spacing, 16
  * nearest neighbours prefer the points displaced toward the query and measure σ low
  * (the 300k facade at σ = 0.044: 0.028); 48 reach far enough to see it. */
constexpr int kNoiseNeighbours = 48;

/** A distinct, deterministic colour per label (golden-ratio hues); grey for none. */
void
labelColour (std::uint32_t label, std::uint8_t& r, std::uint8_t& g, std::uint8_t& b)
{
  if (label == 0) {
    r = g = b = 160;
    return;
  }
  const double h = std::fmod (0.61803398874989485 * label, 1.0) * 6.0;
  const double s = 0.85, v = 0.95;
  const int sector = static_cast<int> (h) % 6;
  const double f = h - std::floor (h);
  const double p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
  double rgb[3];
  switch (sector) {
  case 0: rgb[0] = v, rgb[1] = t, rgb[2] = p; break;
  case 1: rgb[0] = q, rgb[1] = v, rgb[2] = p; break;
  case 2: rgb[0] = p, rgb[1] = v, rgb[2] = t; break;
  case 3: rgb[0] = p, rgb[1] = q, rgb[2] = v; break;
  case 4: rgb[0] = t, rgb[1] = p, rgb[2] = v; break;
  default: rgb[0] = v, rgb[1] = p, rgb[2] = q; break;
  }
  r = static_cast<std::uint8_t> (std::lround (255 * rgb[0]));
  g = static_cast<std::uint8_t> (std::lround (255 * rgb[1]));
  b = static_cast<std::uint8_t> (std::lround (255 * rgb[2]));
}

void
saveLabelsPly (const pcl::PointCloud<PointInstanceLabel>& labels, const std::string& path)
{
  pcl::PointCloud<pcl::PointXYZRGB> coloured;
  coloured.resize (labels.size ());
  for (std::size_t i = 0; i < labels.size (); ++i) {
    auto& q = coloured[i];
    q.x = labels[i].x;
    q.y = labels[i].y;
    q.z = labels[i].z;
    labelColour (labels[i].label, q.r, q.g, q.b);
  }
  coloured.width = static_cast<std::uint32_t> (coloured.size ());
  coloured.height = 1;
  coloured.is_dense = labels.is_dense;
  if (pcl::io::savePLYFileBinary (path, coloured) < 0)
    throw std::runtime_error ("cannot write " + path);
}

json::Value
matrixJson (Eigen::Matrix4d m, const Eigen::Vector3d& offset)
{
  m.topRightCorner<3, 1> () += offset; // model frame → the file's frame
  json::Value rows = json::Value::array ();
  for (int r = 0; r < 4; ++r) {
    json::Value row = json::Value::array ();
    for (int c = 0; c < 4; ++c)
      row.push_back (m (r, c));
    rows.push_back (row);
  }
  return rows;
}

/** The "groups" array of report.json (SPEC.md). */
json::Value
groupsJson (const DetectionResult& detection, const Eigen::Vector3d& offset)
{
  json::Value groups = json::Value::array ();
  for (const auto& g : detection.groups) {
    json::Value jg = json::Value::object ();
    jg["id"] = g.id;
    jg["dimension"] = g.dimension;
    jg["discrete_dimension"] = g.discrete_dimension;
    jg["eigenvalues"] = json::Value::numbers (std::vector<double> (g.eigenvalues.data (), g.eigenvalues.data () + g.eigenvalues.size ()));
    jg["reference_instance"] = g.reference_instance;
    json::Value instances = json::Value::array ();
    for (const auto& inst : g.instances) {
      json::Value ji = json::Value::object ();
      ji["id"] = inst.id;
      ji["label"] = inst.label;
      ji["num_points"] = inst.num_points;
      ji["transform"] = matrixJson (inst.transform, offset);
      ji["coefficients"] =
          json::Value::numbers (std::vector<double> (inst.coefficients.data (), inst.coefficients.data () + inst.coefficients.size ()));
      ji["mahalanobis"] = inst.mahalanobis;
      ji["complete"] = inst.complete;
      instances.push_back (ji);
    }
    jg["instances"] = instances;
    groups.push_back (jg);
  }
  return groups;
}

/** A click farther than this many mean spacings from every input point is an error. */
constexpr double kMaxClickDistanceSpacings = 3.0;

/** The clicks as indices of the cloud's points (nearest point; the clicks are in file
  * coordinates, the cloud in the analysis frame). With check, a click farther than
  * kMaxClickDistanceSpacings spacings from every point is an InputError naming its
  * line. */
std::vector<std::vector<int>>
snapSeeds (const SeedExamples& seeds, const LoadedCloud& in, bool check)
{
  pcl::KdTreeFLANN<pcl::PointNormal> tree;
  tree.setInputCloud (in.cloud);
  std::vector<std::vector<int>> clicks (seeds.numExamples ());
  pcl::Indices nn (1);
  std::vector<float> d2 (1);
  for (std::size_t e = 0; e < seeds.numExamples (); ++e)
    for (std::size_t k = 0; k < seeds.pointsPerExample (); ++k) {
      const Eigen::Vector3d p = seeds.points[e][k] - in.offset;
      pcl::PointNormal q;
      q.x = static_cast<float> (p.x ());
      q.y = static_cast<float> (p.y ());
      q.z = static_cast<float> (p.z ());
      tree.nearestKSearch (q, 1, nn, d2);
      const double d = std::sqrt (static_cast<double> (d2[0]));
      if (check && d > kMaxClickDistanceSpacings * in.scale.spacing) {
        std::ostringstream msg;
        msg << "line " << seeds.lines[e][k] << ": the point (" << seeds.points[e][k].transpose ()
            << ") is " << d << " from the nearest input point, more than " << kMaxClickDistanceSpacings
            << " mean spacings (" << kMaxClickDistanceSpacings * in.scale.spacing << "): not on the surface";
        throw InputError (seeds.file, msg.str ());
      }
      clicks[e].push_back (nn[0]);
    }
  for (std::size_t e = 0; e < clicks.size (); ++e)
    for (std::size_t a = 0; a < clicks[e].size (); ++a)
      for (std::size_t b = 0; b < a; ++b)
        if (clicks[e][a] == clicks[e][b])
          throw InputError (seeds.file, "lines " + std::to_string (seeds.lines[e][b]) + " and " +
                                            std::to_string (seeds.lines[e][a]) +
                                            " click the same point of the cloud (example '" + seeds.tags[e] + "')");
  return clicks;
}

} // namespace

int
main (int argc, char** argv)
{
  return tools::runTool ([&] {
    tools::ArgParser args (
        "pcl_subsym_detect", "INPUT -o OUTDIR [--config F] [--seeds SEEDS.txt] [--poisson] [-v]",
        "Find subspace symmetries (repeated, non-rigidly varying parts) in a point cloud or mesh\n"
        "(PCD, PLY, OBJ or XYZ text) and write OUTDIR/report.json, labels.pcd and labels.ply.\n"
        "Stages: load and check, noise estimate and Poisson resampling of noisy input, signed\n"
        "curvature, crease lines, feature graph, randomized graph matching, a discrete subspace\n"
        "model (Procrustes + PCA) per group of complete matches, refinement of the partial\n"
        "matches against the crease points (Mahalanobis <= 3), each instance's dense region, a\n"
        "thin-plate warp of the reference region onto every other instance (dense\n"
        "correspondences, u v w in labels.pcd) and the dense subspace model.\n"
        "With --seeds, the semi-supervised mode: the clicked examples' descriptors find the feature\n"
        "points, their geodesic Voronoi graph carries the clicked pattern, and its matches form the group.\n"
        "No group found is a success (exit 0).\n"
        "Parameters (--print-config lists them with their values): general, normals,\n"
        "poisson, curvature, creases, graph, matching, subspace, dense; see the README's parameter table.");
    args.addOption ("--seeds", "SEEDS.txt",
                    "semi-supervised: clicked points 'x y z instance' a line (file coordinates, # comments); the k-th "
                    "point of every example corresponds; at least 2 examples of at least 3 points");
    args.addFlag ("--poisson", "Poisson-resample first (automatic above poisson.auto_noise_spacing); labels map back");
    tools::StandardRun run;
    if (!tools::parseStandardRun (args, argc, argv, run))
      return 0;
    const Parameters& params = run.params;
    const std::string& input = run.input;
    const std::string& outdir = run.outdir;
    const bool verbose = run.verbose;

    pcl::console::TicToc total, stage;
    total.tic ();
    json::Value timings = json::Value::object ();

    stage.tic ();
    LoadedCloud in = tools::loadInput (input, params, verbose);
    timings["load"] = stage.toc () / 1000.0;
    const bool seeded = args.has ("seeds");
    SeedExamples seeds;
    if (seeded) {
      seeds = loadSeeds (args.get ("seeds"));
      snapSeeds (seeds, in, true);
      if (verbose)
        std::cerr << "seeds: " << seeds.numExamples () << " examples of " << seeds.pointsPerExample ()
                  << " points from " << seeds.file << std::endl;
    }
    if (verbose)
      std::cerr << "load: " << timings["load"].asNumber () << " s" << std::endl;
    // Noise level: decides the automatic resampling and the Poisson cell size.
    stage.tic ();
    const double noise = estimateNoise (*in.cloud, kNoiseNeighbours, 20000, params.general.threads);
    timings["noise"] = stage.toc () / 1000.0;
    // The seeded mode resamples only when asked: its descriptors and region images average
    // over balls and cells, and the resampling's cell (about 3 σ) is coarse enough at
    // 0.5 % noise to erase the parts (measured on the 100k facade, σ = 1.1 spacings:
    // 6 of 15 windows after resampling, 14 of 15 without).
    const bool resample = args.has ("poisson") || (!seeded && params.poisson.auto_noise_spacing > 0.0 &&
                                                   noise > params.poisson.auto_noise_spacing * in.scale.spacing);
    if (verbose)
      std::cerr << "noise: estimated sigma " << noise << " (" << noise / in.scale.spacing << " spacings), "
                << (args.has ("poisson") ? "resampling (--poisson)"
                    : resample ? "resampling (above poisson.auto_noise_spacing)"
                               : seeded ? "no resampling (seeded: only with --poisson)" : "no resampling")
                << ", " << timings["noise"].asNumber () << " s" << std::endl;
    if (resample) {
      stage.tic ();
      PoissonOptions po;
      po.noise = noise;
      po.noise_cells = params.poisson.noise_cells;
      po.depth = params.poisson.depth;
      po.cell_spacing = params.poisson.cell_spacing;
      po.samples_per_node = static_cast<float> (params.poisson.samples_per_node);
      po.point_weight = static_cast<float> (params.poisson.point_weight);
      po.trim_spacing = params.poisson.trim_spacing;
      po.threads = params.general.threads;
      std::vector<int> row_to_analysis;
      const std::size_t before = in.cloud->size ();
      in = poissonResample (in, po, row_to_analysis);
      timings["poisson"] = stage.toc () / 1000.0;
      if (verbose)
        std::cerr << "poisson: " << before << " points resampled to " << in.cloud->size () << " mesh vertices, "
                  << in.polygons.size () << " faces, mean spacing " << in.scale.spacing << ", "
                  << timings["poisson"].asNumber () << " s" << std::endl;
    }

    Pipeline pipeline (params);
    if (verbose)
      pipeline.setProgress ([] (const std::string& name, const std::string& msg) {
        std::cerr << name << ": " << msg << std::endl;
      });
    FeatureResult features = pipeline.computeFeatures (in);
    DetectionResult detection;
    json::Value seeded_report = json::Value::object ();
    if (seeded) {
      const SeededFeatures s = pipeline.computeSeeded (in, features, snapSeeds (seeds, in, false));
      if (s.matches.groups.empty ())
        throw InputError (seeds.file, "the first example's clicks are not connected on the surface");
      features = s.features;
      detection = pipeline.detectSymmetries (in, features, s.matches);
      seeded_report["examples"] = seeds.numExamples ();
      seeded_report["points_per_example"] = seeds.pointsPerExample ();
      seeded_report["descriptor_radius"] = s.descriptor_radius;
      seeded_report["working_points"] = s.samples;
      seeded_report["candidates"] = s.candidates;
      seeded_report["feature_points"] = s.feature_points;
      seeded_report["pattern_edges"] = s.pattern.size ();
      seeded_report["matches"] = s.matches_found;
      seeded_report["sigma_descr"] = json::Value::numbers (s.sigma);
    } else
      detection = pipeline.detectSymmetries (in, features);
    pipeline.computeDense (in, features, detection);
    pcl::PointCloud<PointInstanceLabel> labels;
    pipeline.labelPoints (in, detection, labels);
    for (const auto& t : pipeline.timings ())
      timings[t.first] = t.second;

    tools::OutputFiles out;
    out.makeDirectory (outdir);
    json::Value report = json::Value::object ();
    report["input"] = input;
    report["num_points"] = in.num_input_points;
    report["noise_estimate"] = noise;
    report["resampled"] = resample;
    report["mode"] = seeded ? "seeded" : "automatic";
    if (seeded)
      report["seeded"] = seeded_report;
    report["parameters"] = params.toJson ();
    report["groups"] = groupsJson (detection, in.offset);

    stage.tic ();
    if (pcl::io::savePCDFileBinary (out.path (outdir + "/labels.pcd"), labels) < 0)
      throw std::runtime_error ("cannot write labels.pcd");
    saveLabelsPly (labels, out.path (outdir + "/labels.ply"));
    if (seeded) {
      // The seeded feature graph (feature points and their dual edges), for inspection.
      std::string error;
      if (!saveGraphJson (out.path (outdir + "/seeded_graph.json"), features.graph, &error))
        throw std::runtime_error ("cannot write seeded_graph.json: " + error);
    }
    timings["write"] = stage.toc () / 1000.0;
    timings["total"] = total.toc () / 1000.0;
    report["timings_s"] = timings;
    tools::writeTextFile (out.path (outdir + "/report.json"), report.dump () + "\n");
    out.commit ();

    std::cout << "pcl_subsym_detect: " << input << ": " << in.num_input_points << " points";
    if (in.num_dropped)
      std::cout << " (" << in.num_dropped << " non-finite dropped)";
    std::cout << ", feature graph " << features.graph.nodes.size () << " nodes, " << features.graph.edges.size ()
              << " edges\n";
    if (detection.groups.empty ())
      std::cout << "no symmetry groups found\n";
    for (const auto& g : detection.groups) {
      int complete = 0;
      std::size_t points = 0;
      for (const auto& inst : g.instances) {
        complete += inst.complete;
        points += inst.num_points;
      }
      std::cout << "group " << g.id << ": " << g.instances.size () << " instances (" << complete << " complete, "
                << g.instances.size () - complete << " refined partial), dimension " << g.dimension << ", "
                << points << " points labelled\n";
    }
    std::cout << "wrote " << outdir << "/report.json, labels.pcd, labels.ply in " << timings["total"].asNumber ()
              << " s" << std::endl;
    return 0;
  });
}
