#include "detection_run.h"
#include "output_rows.h"

#include <pcl_subsym/io/graph_io.h>
#include <pcl_subsym/io/input_error.h>
#include <pcl_subsym/io/seeds_io.h>
#include <pcl_subsym/surface/poisson_resampling.h>

#include <pcl/console/time.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/kdtree/kdtree_flann.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <iostream>
#include <sstream>

namespace pcl_subsym
{
namespace tools
{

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

void
addDetectOptions (ArgParser& args)
{
  args.addOption ("--seeds", "SEEDS.txt",
                  "semi-supervised: clicked points 'x y z instance' a line (file coordinates, # comments); the k-th "
                  "point of every example corresponds; at least 2 examples of at least 3 points");
  args.addFlag ("--poisson", "Poisson-resample first (automatic above poisson.auto_noise_spacing); labels map back");
}

DetectOptions
readDetectOptions (const ArgParser& args, bool verbose)
{
  DetectOptions o;
  o.seeds = args.get ("seeds");
  o.poisson = args.has ("poisson");
  o.verbose = verbose;
  return o;
}

DetectionRun
runDetection (const std::string& input_path, const LoadedCloud& input, const Parameters& params,
              const DetectOptions& options)
{
  const bool verbose = options.verbose;
  pcl::console::TicToc stage;
  DetectionRun run;
  run.seeded = !options.seeds.empty ();
  LoadedCloud in = input;
  SeedExamples seeds;
  if (run.seeded) {
    seeds = loadSeeds (options.seeds);
    snapSeeds (seeds, in, true);
    if (verbose)
      std::cerr << "seeds: " << seeds.numExamples () << " examples of " << seeds.pointsPerExample ()
                << " points from " << seeds.file << std::endl;
  }
  // Noise level: decides the automatic resampling and the Poisson cell size.
  stage.tic ();
  const double noise = estimateNoise (*in.cloud, kNoiseNeighbours, 20000, params.general.threads);
  run.timings["noise"] = stage.toc () / 1000.0;
  // The seeded mode resamples only when asked: its descriptors and region images average
  // over balls and cells, and the resampling's cell (about 3 σ) is coarse enough at
  // 0.5 % noise to erase the parts (measured on the 100k facade, σ = 1.1 spacings:
  // 6 of 15 windows after resampling, 14 of 15 without).
  const bool resample = options.poisson || (!run.seeded && params.poisson.auto_noise_spacing > 0.0 &&
                                            noise > params.poisson.auto_noise_spacing * in.scale.spacing);
  if (verbose)
    std::cerr << "noise: estimated sigma " << noise << " (" << noise / in.scale.spacing << " spacings), "
              << (options.poisson ? "resampling (--poisson)"
                  : resample      ? "resampling (above poisson.auto_noise_spacing)"
                  : run.seeded    ? "no resampling (seeded: only with --poisson)"
                                  : "no resampling")
              << ", " << run.timings["noise"].asNumber () << " s" << std::endl;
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
    run.timings["poisson"] = stage.toc () / 1000.0;
    if (verbose)
      std::cerr << "poisson: " << before << " points resampled to " << in.cloud->size () << " mesh vertices, "
                << in.polygons.size () << " faces, mean spacing " << in.scale.spacing << ", "
                << run.timings["poisson"].asNumber () << " s" << std::endl;
  }

  Pipeline pipeline (params);
  if (verbose)
    pipeline.setProgress ([] (const std::string& name, const std::string& msg) {
      std::cerr << name << ": " << msg << std::endl;
    });
  run.features = pipeline.computeFeatures (in);
  json::Value seeded_report = json::Value::object ();
  if (run.seeded) {
    const SeededFeatures s = pipeline.computeSeeded (in, run.features, snapSeeds (seeds, in, false));
    if (s.matches.groups.empty ())
      throw InputError (seeds.file, "the first example's clicks are not connected on the surface");
    run.features = s.features;
    run.detection = pipeline.detectSymmetries (in, run.features, s.matches);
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
    run.detection = pipeline.detectSymmetries (in, run.features);
  pipeline.computeDense (in, run.features, run.detection);
  pipeline.labelPoints (in, run.detection, run.labels);
  for (const auto& t : pipeline.timings ())
    run.timings[t.first] = t.second;

  json::Value& report = run.report;
  report["input"] = input_path;
  report["num_points"] = in.num_input_points;
  report["noise_estimate"] = noise;
  report["resampled"] = resample;
  report["mode"] = run.seeded ? "seeded" : "automatic";
  if (run.seeded)
    report["seeded"] = seeded_report;
  report["parameters"] = params.toJson ();
  report["groups"] = groupsJson (run.detection, in.offset);
  run.analysis = std::move (in);
  return run;
}

void
writeDetectionFiles (const DetectionRun& run, const std::string& outdir, OutputFiles& out)
{
  if (pcl::io::savePCDFileBinary (out.path (outdir + "/labels.pcd"), run.labels) < 0)
    throw std::runtime_error ("cannot write labels.pcd");
  saveLabelsPly (run.labels, out.path (outdir + "/labels.ply"));
  if (run.seeded) {
    // The seeded feature graph (feature points and their dual edges), for inspection.
    std::string error;
    if (!saveGraphJson (out.path (outdir + "/seeded_graph.json"), run.features.graph, &error))
      throw std::runtime_error ("cannot write seeded_graph.json: " + error);
  }
}

void
printDetectionSummary (const std::string& tool, const std::string& input, const DetectionRun& run)
{
  const LoadedCloud& in = run.analysis;
  std::cout << tool << ": " << input << ": " << in.num_input_points << " points";
  if (in.num_dropped)
    std::cout << " (" << in.num_dropped << " non-finite dropped)";
  std::cout << ", feature graph " << run.features.graph.nodes.size () << " nodes, " << run.features.graph.edges.size ()
            << " edges\n";
  if (run.detection.groups.empty ())
    std::cout << "no symmetry groups found\n";
  for (const auto& g : run.detection.groups) {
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
}

DetectionFiles
loadDetectionFiles (const std::string& outdir, std::size_t num_rows, const std::string& input_path)
{
  DetectionFiles files;
  const std::string labels_path = outdir + "/labels.pcd";
  const std::string report_path = outdir + "/report.json";
  if (!std::filesystem::is_directory (outdir))
    throw InputError (outdir, "no such directory (--result wants a pcl_subsym_detect output directory)");
  if (!std::filesystem::is_regular_file (labels_path))
    throw InputError (labels_path, "missing (--result wants a pcl_subsym_detect output directory)");
  pcl::PCLPointCloud2 blob;
  if (pcl::io::loadPCDFile (labels_path, blob) < 0)
    throw InputError (labels_path, "unreadable PCD file");
  for (const char* f : {"x", "y", "z", "label", "group", "u", "v", "w"})
    if (!blobField (blob, f))
      throw InputError (labels_path, std::string ("has no field '") + f + "' (not a pcl_subsym_detect labels.pcd)");
  pcl::fromPCLPointCloud2 (blob, files.labels);
  if (files.labels.size () != num_rows)
    throw InputError (labels_path, "has " + std::to_string (files.labels.size ()) + " rows but " + input_path +
                                       " has " + std::to_string (num_rows) +
                                       " points (a detection of another file?)");
  if (std::filesystem::is_regular_file (report_path))
    files.report = json::parseFile (report_path);
  else
    throw InputError (report_path, "missing (--result wants a pcl_subsym_detect output directory)");
  return files;
}

std::map<int, std::uint32_t>
referenceLabels (const json::Value& report)
{
  std::map<int, std::uint32_t> refs;
  const json::Value* groups = report.find ("groups");
  if (!groups || !groups->isArray ())
    return refs;
  for (const auto& g : groups->elements ()) {
    if (!g.contains ("id") || !g.contains ("reference_instance") || !g.contains ("instances"))
      continue;
    const long long ref = g.at ("reference_instance").asInt ();
    for (const auto& inst : g.at ("instances").elements ())
      if (inst.contains ("id") && inst.at ("id").asInt () == ref && inst.contains ("label"))
        refs[static_cast<int> (g.at ("id").asInt ())] = static_cast<std::uint32_t> (inst.at ("label").asInt ());
  }
  return refs;
}

pcl::PointCloud<PointInstanceLabel>::Ptr
analysisLabels (const LoadedCloud& input, const pcl::PointCloud<PointInstanceLabel>& rows)
{
  auto labels = pcl::make_shared<pcl::PointCloud<PointInstanceLabel>> ();
  labels->resize (input.cloud->size ());
  for (std::size_t i = 0; i < input.cloud->size (); ++i) {
    PointInstanceLabel q = rows[input.input_index[i]];
    const auto& p = (*input.cloud)[i];
    q.x = p.x;
    q.y = p.y;
    q.z = p.z;
    if (q.label != 0 && std::isfinite (q.u)) {
      q.u = static_cast<float> (static_cast<double> (q.u) - input.offset.x ());
      q.v = static_cast<float> (static_cast<double> (q.v) - input.offset.y ());
      q.w = static_cast<float> (static_cast<double> (q.w) - input.offset.z ());
    }
    (*labels)[i] = q;
  }
  labels->width = static_cast<std::uint32_t> (labels->size ());
  labels->height = 1;
  return labels;
}

double
estimateInputNoise (const LoadedCloud& input, const Parameters& params)
{
  return estimateNoise (*input.cloud, kNoiseNeighbours, 20000, params.general.threads);
}

void
addApplicationOptions (ArgParser& args)
{
  args.addOption ("--result", "OUTDIR",
                  "an earlier pcl_subsym_detect output of INPUT (labels.pcd, report.json); without it the detection "
                  "runs here");
  addDetectOptions (args);
}

bool
parseApplicationRun (ArgParser& args, int argc, char** argv, const std::string& output_value,
                     const std::string& output_help, ApplicationRun& run)
{
  args.addOption ("-o,--output", output_value, output_help);
  addApplicationOptions (args);
  addConfigOptions (args);
  args.addFlag ("-v,--verbose", "progress on stderr");
  args.setPositionals ("INPUT", 0, 1);
  if (!args.parse (argc, argv))
    return false;
  bool print_only = false;
  run.params = readParameters (args, print_only);
  if (print_only)
    return false;
  if (args.positionals ().empty ())
    throw UsageError ("missing INPUT (see --help)");
  if (!args.has ("output"))
    throw UsageError ("missing -o " + output_value + " (see --help)");
  run.input = args.positionals ()[0];
  run.output = args.get ("output");
  checkCloudOutputPath (run.output);
  run.verbose = args.has ("verbose");
  return true;
}

ApplicationInput
loadApplicationInput (const std::string& input_path, const Parameters& params, const ArgParser& args, bool verbose)
{
  ApplicationInput app;
  pcl::console::TicToc clock;
  clock.tic ();
  app.input = loadInput (input_path, params, verbose);
  app.load_s = clock.toc () / 1000.0;
  clock.tic ();
  if (args.has ("result")) {
    if (args.has ("seeds") || args.has ("poisson"))
      throw UsageError ("--seeds and --poisson are detection options: not with --result");
    DetectionFiles files = loadDetectionFiles (args.get ("result"), app.input.num_input_points, input_path);
    app.rows = std::move (files.labels);
    app.report = std::move (files.report);
    if (verbose)
      std::cerr << "result: read " << args.get ("result") << "/labels.pcd and report.json" << std::endl;
  }
  else {
    if (verbose)
      std::cerr << "no --result: running the detection" << std::endl;
    DetectionRun run = runDetection (input_path, app.input, params, readDetectOptions (args, verbose));
    app.rows = std::move (run.labels);
    app.report = std::move (run.report);
  }
  app.detect_s = clock.toc () / 1000.0;
  app.references = referenceLabels (app.report);
  app.labels = analysisLabels (app.input, app.rows);
  return app;
}

} // namespace tools
} // namespace pcl_subsym
