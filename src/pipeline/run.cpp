/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Pipeline::run: the whole job on a loaded cloud (the surface test, the noise estimate and
 * the Poisson resampling of noisy input, then the stages), as pcl_subsym_detect runs it.
 */
#include <pcl_subsym/io/input_error.h>
#include <pcl_subsym/io/seeds_io.h>
#include <pcl_subsym/pipeline/pipeline.h>
#include <pcl_subsym/search/kdtree.h>
#include <pcl_subsym/surface/poisson_resampling.h>

#include "pipeline_detail.h"

#include <pcl/console/time.h>

#include <algorithm>
#include <sstream>

namespace pcl_subsym
{

namespace
{

/** The fraction of the analysis cloud's points that the detection's instances cover: how
  * much of the surface a run explains by repeated parts, the measure its alternatives
  * (relaxed degrees, finer fits) are compared by. */
double
coveredFraction (const DenseDetection& detection, std::size_t points)
{
  std::size_t covered = 0;
  for (const auto& g : detection.groups)
    for (const auto& inst : g.instances)
      covered += inst.dense_indices.size ();
  return (points == 0 ? 0.0 : static_cast<double> (covered) / static_cast<double> (points));
}

/** Whether two graph matchings found the same groups: the same source subgraphs and
  * every instance with the same edge and node maps and the same figures. */
bool
sameInstance (const GraphInstance& a, const GraphInstance& b)
{
  if (a.nodes != b.nodes || a.edges != b.edges || a.covered_edges != b.covered_edges || a.coverage != b.coverage ||
      a.complete != b.complete || a.deviation != b.deviation || a.cost != b.cost ||
      a.elements.size () != b.elements.size ())
    return (false);
  const auto sameChain = [] (const std::vector<OrientedEdge>& x, const std::vector<OrientedEdge>& y) {
    return (x.size () == y.size () && std::equal (x.begin (), x.end (), y.begin (), [] (const auto& u, const auto& v) {
              return (u.edge == v.edge && u.reversed == v.reversed);
            }));
  };
  for (std::size_t k = 0; k < a.elements.size (); ++k)
    if (!sameChain (a.elements[k].source, b.elements[k].source) ||
        !sameChain (a.elements[k].target, b.elements[k].target))
      return (false);
  return (true);
}

bool
sameGroups (const GraphMatchingResult& a, const GraphMatchingResult& b)
{
  if (a.groups.size () != b.groups.size ())
    return (false);
  for (std::size_t g = 0; g < a.groups.size (); ++g) {
    const GraphMatchGroup& x = a.groups[g];
    const GraphMatchGroup& y = b.groups[g];
    if (x.source_edges != y.source_edges || x.source_nodes != y.source_nodes || x.score != y.score ||
        x.num_complete != y.num_complete || x.instances.size () != y.instances.size () ||
        !sameInstance (x.reference, y.reference))
      return (false);
    for (std::size_t i = 0; i < x.instances.size (); ++i)
      if (!sameInstance (x.instances[i], y.instances[i]))
        return (false);
  }
  return (true);
}

} // namespace

PipelineRun
Pipeline::run (const LoadedCloud& input, const SeedExamples* seeds, bool poisson)
{
  pcl::console::TicToc stage;
  PipelineRun run;
  GraphMatchingResult strict_matches;
  run.seeded = seeds != nullptr;
  LoadedCloud in = input;
  // Clicks off the surface are the user's mistake: refuse them before any work.
  if (run.seeded)
    snapSeeds (*seeds, in, true);

  // Points that fill a volume have no surface whose parts could repeat: nothing found,
  // without running the stages (the seeded mode trusts the user's examples). Measured on
  // the input, before any resampling turns the volume into a mesh.
  stage.tic ();
  run.surface_variation = medianSurfaceVariation (*in.cloud);
  timings_.emplace_back ("surface", stage.toc () / 1000.0);
  run.volume = !run.seeded && run.surface_variation > kMaxSurfaceVariation;
  {
    std::ostringstream msg;
    msg << "median surface variation " << run.surface_variation << " at 256 neighbours"
        << (run.volume ? ", above " + std::to_string (kMaxSurfaceVariation) + ": the points fill a volume" : "") << ", "
        << timings_.back ().second << " s";
    report ("surface", msg.str ());
  }

  // Noise level: decides the automatic resampling and the Poisson cell size.
  stage.tic ();
  run.noise = estimateNoise (*in.cloud, kNoiseNeighbours, 20000, params_.general.threads);
  timings_.emplace_back ("noise", stage.toc () / 1000.0);
  // The seeded mode resamples only when asked: its descriptors and region images average
  // over balls and cells, and the resampling's cell (about 3 σ) is coarse enough at
  // 0.5 % noise to erase the parts (measured on the 100k facade, σ = 1.1 spacings:
  // 6 of 15 windows after resampling, 14 of 15 without).
  run.resampled = !run.volume && (poisson || (!run.seeded && params_.poisson.auto_noise_spacing > 0.0 &&
                                              run.noise > params_.poisson.auto_noise_spacing * in.scale.spacing));
  {
    std::ostringstream msg;
    msg << "estimated sigma " << run.noise << " (" << run.noise / in.scale.spacing << " spacings), "
        << (poisson         ? "resampling (asked for)"
            : run.resampled ? "resampling (above poisson.auto_noise_spacing)"
            : run.seeded    ? "no resampling (seeded: only when asked for)"
                            : "no resampling")
        << ", " << timings_.back ().second << " s";
    report ("noise", msg.str ());
  }
  if (run.resampled) {
    stage.tic ();
    PoissonOptions po;
    po.noise = run.noise;
    po.noise_cells = params_.poisson.noise_cells;
    po.depth = params_.poisson.depth;
    po.cell_spacing = params_.poisson.cell_spacing;
    po.samples_per_node = static_cast<float> (params_.poisson.samples_per_node);
    po.point_weight = static_cast<float> (params_.poisson.point_weight);
    po.trim_spacing = params_.poisson.trim_spacing;
    po.threads = params_.general.threads;
    std::vector<int> row_to_analysis;
    const std::size_t before = in.cloud->size ();
    in = poissonResample (in, po, row_to_analysis);
    timings_.emplace_back ("poisson", stage.toc () / 1000.0);
    std::ostringstream msg;
    msg << before << " points resampled to " << in.cloud->size () << " mesh vertices, " << in.polygons.size ()
        << " faces, mean spacing " << in.scale.spacing << ", " << timings_.back ().second << " s";
    report ("poisson", msg.str ());
  }

  if (run.volume) {
    // No stage runs; the labels say "no instance" for every row.
  }
  else if (run.seeded) {
    run.features = computeFeatures (in);
    run.seeded_features = computeSeeded (in, run.features, snapSeeds (*seeds, in, false));
    if (run.seeded_features.matches.groups.empty ())
      throw InputError (seeds->file, "the first example's clicks are not connected on the surface");
    run.features = run.seeded_features.features;
    run.discrete = detectSymmetries (in, run.features, run.seeded_features.matches);
  }
  else {
    run.features = computeFeatures (in);
    strict_matches = matchGraph (run.features);
    run.discrete = detectSymmetries (in, run.features, strict_matches);
  }
  // (On a volume the detection is empty: the dense stage has nothing to do.) The regions
  // decide between the strict and the relaxed degree rule; only the run kept is warped.
  run.detection = computeRegions (in, run.features, run.discrete);
  run.max_degree_difference = params_.matching.max_degree_difference;
  run.coverage = coveredFraction (run.detection, in.cloud->size ());
  if (!run.seeded && !run.volume && params_.matching.relaxed_degree)
    tryRelaxedDegree (in, strict_matches, run);
  if (!run.seeded && !run.volume && !params_.creases.borders && params_.creases.try_borders)
    tryBorders (in, run);
  run.detection = computeCorrespondences (in, run.features, run.detection);
  run.labels = labelPoints (in, run.detection);
  run.radius_spacing = params_.curvature.radius_spacing;
  if (!run.seeded && !run.volume && params_.curvature.finer_fallback && run.detection.groups.empty () &&
      run.discrete.matching.budget_exhausted)
    tryFinerScales (in, run);
  run.analysis = std::move (in);
  return run;
}

void
Pipeline::tryRelaxedDegree (const LoadedCloud& in, const GraphMatchingResult& strict_matches, PipelineRun& run)
{
  pcl::console::TicToc clock;
  clock.tic ();
  Parameters relaxed = params_;
  relaxed.matching.max_degree_difference = params_.matching.max_degree_difference + 1;
  Pipeline stages (relaxed);
  if (progress_)
    stages.setProgress ([this, &relaxed] (const std::string& name, const std::string& msg) {
      progress_ (name, "(degrees within " + std::to_string (relaxed.matching.max_degree_difference) + ") " + msg);
    });
  const GraphMatchingResult matches = stages.matchGraph (run.features);
  // The same groups give the same detection (the later stages do not read the degree
  // tolerance): the strict run stands, without repeating its work.
  const bool same = sameGroups (matches, strict_matches);
  if (same)
    run.relaxed_coverage = run.coverage;
  else {
    DiscreteDetection discrete = stages.detectSymmetries (in, run.features, matches);
    DenseDetection detection = stages.computeRegions (in, run.features, discrete);
    run.relaxed_coverage = coveredFraction (detection, in.cloud->size ());
    if (run.relaxed_coverage > run.coverage) {
      run.discrete = std::move (discrete);
      run.detection = std::move (detection);
      run.max_degree_difference = relaxed.matching.max_degree_difference;
    }
  }
  timings_.emplace_back ("relaxed_degree", clock.toc () / 1000.0);
  std::ostringstream msg;
  msg << "coverage " << run.coverage << " with degrees within " << params_.matching.max_degree_difference << ", "
      << run.relaxed_coverage << " within " << relaxed.matching.max_degree_difference
      << (same ? " (the same groups)" : "") << ": kept " << run.max_degree_difference << ", " << timings_.back ().second
      << " s";
  report ("relaxed_degree", msg.str ());
}

void
Pipeline::tryBorders (const LoadedCloud& in, PipelineRun& run)
{
  pcl::console::TicToc clock;
  clock.tic ();
  Parameters with_borders = params_;
  with_borders.creases.borders = true;
  Pipeline stages (with_borders);
  if (progress_)
    stages.setProgress ([this] (const std::string& name, const std::string& msg) {
      progress_ (name, "(with border lines) " + msg);
    });
  // The crease stage does not read the border options: the border graph is the crease
  // lines of the run with the border lines added, which only its graph has to see again.
  PipelineRun alt;
  alt.features = run.features;
  // Unsorted: the border test reads its neighbours as a set.
  pcl_subsym::SearchKdTree<pcl::PointNormal>::Ptr tree (new pcl_subsym::SearchKdTree<pcl::PointNormal> (false));
  tree->setInputCloud (in.cloud);
  run.border_lines = stages.addBorderLines (in, tree, alt.features);
  const double crease_coverage = std::max (run.coverage, std::max (run.relaxed_coverage, 0.0));
  if (run.border_lines > 0) {
    stages.buildGraph (alt.features);
    const GraphMatchingResult matches = stages.matchGraph (alt.features);
    alt.discrete = stages.detectSymmetries (in, alt.features, matches);
    alt.detection = stages.computeRegions (in, alt.features, alt.discrete);
    alt.coverage = coveredFraction (alt.detection, in.cloud->size ());
    alt.max_degree_difference = params_.matching.max_degree_difference;
    if (params_.matching.relaxed_degree)
      stages.tryRelaxedDegree (in, matches, alt);
    run.border_coverage = std::max (alt.coverage, alt.relaxed_coverage);
    run.borders_kept = run.border_coverage > 0.0 && run.border_coverage >= params_.creases.borders_gain * crease_coverage;
    if (run.borders_kept) {
      run.features = std::move (alt.features);
      run.discrete = std::move (alt.discrete);
      run.detection = std::move (alt.detection);
      run.max_degree_difference = alt.max_degree_difference;
    }
  }
  timings_.emplace_back ("borders", clock.toc () / 1000.0);
  std::ostringstream msg;
  if (run.border_lines == 0)
    msg << "no border lines";
  else
    msg << run.border_lines << " border lines; coverage " << crease_coverage << " of the crease graph, "
        << run.border_coverage << " with the border lines (degrees within " << alt.max_degree_difference
        << "): kept " << (run.borders_kept ? "the border graph" : "the crease graph");
  msg << ", " << timings_.back ().second << " s";
  report ("borders", msg.str ());
}

void
Pipeline::tryFinerScales (const LoadedCloud& in, PipelineRun& run)
{
  // No group, though the matching spent its whole budget: the graph has candidates but
  // every match overlaps its own copies, as when repeated parts stand closer together
  // than the curvature fit resolves and their creases merge into one lattice (keys a
  // gap of 1.6 fit radii apart). Finer fits separate them; of the runs, the one whose
  // instances cover the most of the surface wins (on the 100k keyboards at 3.1, 2.5 and
  // 2.0 spacings the coverage and the F1 against the truth rank the radii alike, and a
  // still finer fit breaks the creases into noise: 1.7 spacings covered half as much).
  pcl::console::TicToc clock;
  clock.tic ();
  // The finer runs' progress, prefixed with their fit radius.
  const auto reportAtRadius = [this] (Pipeline& stages, double radius_spacing) {
    if (progress_)
      stages.setProgress ([this, radius_spacing] (const std::string& name, const std::string& msg) {
        std::ostringstream prefixed;
        prefixed << "(fit radius " << radius_spacing << " spacings) " << msg;
        progress_ (name, prefixed.str ());
      });
  };
  double best_coverage = 0.0;
  for (const double factor : {0.8, 0.65}) {
    Parameters finer = params_;
    finer.curvature.radius_spacing = std::max (1.5, factor * params_.curvature.radius_spacing);
    Pipeline stages (finer);
    reportAtRadius (stages, finer.curvature.radius_spacing);
    // The paper's degree rule only: the relaxed rule at the finer fits was kept by its
    // coverage on the 100k keyboard of seed 2 and scored F1 0.70 from the file, 0.55 on
    // the same scene in memory, where the strict rule scores 0.67: no gain to pay for.
    Features features = stages.computeFeatures (in);
    DiscreteDetection discrete = stages.detectSymmetries (in, features);
    DenseDetection detection = stages.computeRegions (in, features, discrete);
    const double coverage = coveredFraction (detection, in.cloud->size ());
    run.finer_runs.emplace_back (finer.curvature.radius_spacing, coverage);
    if (coverage > best_coverage) {
      best_coverage = coverage;
      run.features = std::move (features);
      run.discrete = std::move (discrete);
      run.detection = std::move (detection);
      run.radius_spacing = finer.curvature.radius_spacing;
      run.max_degree_difference = params_.matching.max_degree_difference;
    }
  }
  // Only the run kept is warped.
  if (run.radius_spacing != params_.curvature.radius_spacing) {
    Parameters kept = params_;
    kept.curvature.radius_spacing = run.radius_spacing;
    Pipeline stages (kept);
    reportAtRadius (stages, kept.curvature.radius_spacing);
    run.detection = stages.computeCorrespondences (in, run.features, run.detection);
    run.labels = stages.labelPoints (in, run.detection);
  }
  timings_.emplace_back ("finer_fallback", clock.toc () / 1000.0);
  std::ostringstream msg;
  msg << "no group at " << params_.curvature.radius_spacing << " spacings with the matching's budget spent; coverage";
  for (const auto& [radius, coverage] : run.finer_runs)
    msg << " " << coverage << " at " << radius;
  msg << ": " << (run.radius_spacing != params_.curvature.radius_spacing ? "kept " : "kept none, ")
      << run.radius_spacing << " spacings, " << timings_.back ().second << " s";
  report ("finer_fallback", msg.str ());
}

} // namespace pcl_subsym
