#include <pcl_subsym/pipeline/parameters.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <limits>
#include <vector>

namespace pcl_subsym
{

namespace
{
/** One table describes every parameter: its name, where it lives, its range and what it
  * means. Reading, writing, validating and documenting all walk this table, so a new
  * parameter is one line here. */
struct Descriptor
{
  std::string group, key, doc;
  enum class Kind { Int, Double, Bool } kind;
  double min, max;
  std::function<void*(Parameters&)> ref;
  std::string
  name () const
  {
    return group + "." + key;
  }
};

template <typename Member>
Descriptor
make (const char* group, const char* key, Descriptor::Kind kind, double min, double max, const char* doc, Member member)
{
  Descriptor d;
  d.group = group;
  d.key = key;
  d.doc = doc;
  d.kind = kind;
  d.min = min;
  d.max = max;
  d.ref = [member] (Parameters& p) -> void* { return static_cast<void*> (&member (p)); };
  return d;
}

const std::vector<Descriptor>&
table ()
{
  using K = Descriptor::Kind;
  constexpr double inf = std::numeric_limits<double>::infinity ();
  static const std::vector<Descriptor> t = {
      make ("general", "seed", K::Int, 0, 2147483647, "seed of every random choice (same seed, same result)",
            [] (Parameters& p) -> int& { return p.general.seed; }),
      make ("general", "threads", K::Int, 0, 1024, "worker threads, 0 = all cores",
            [] (Parameters& p) -> int& { return p.general.threads; }),
      make ("normals", "k", K::Int, 3, 1000, "neighbours for normal estimation when the file has no normals",
            [] (Parameters& p) -> int& { return p.normals.k; }),
      make ("normals", "recompute", K::Bool, 0, 1, "re-estimate normals even when the file has them",
            [] (Parameters& p) -> bool& { return p.normals.recompute; }),
      make ("poisson", "depth", K::Int, 0, 16,
            "octree depth of the Poisson resampling (--poisson), 0 = from the spacing",
            [] (Parameters& p) -> int& { return p.poisson.depth; }),
      make ("poisson", "cell_spacing", K::Double, 0.1, 100,
            "automatic depth: the finest octree cell is at most this many point spacings",
            [] (Parameters& p) -> double& { return p.poisson.cell_spacing; }),
      make ("poisson", "samples_per_node", K::Double, 1, 100, "fewest points per octree leaf (PoissonRecon's 1.5)",
            [] (Parameters& p) -> double& { return p.poisson.samples_per_node; }),
      make ("poisson", "point_weight", K::Double, 0, 1000, "screening weight pulling the surface through the points",
            [] (Parameters& p) -> double& { return p.poisson.point_weight; }),
      make ("poisson", "trim_spacing", K::Double, 0, 1000,
            "mesh vertices farther than this many spacings from every input point are trimmed, 0 = none",
            [] (Parameters& p) -> double& { return p.poisson.trim_spacing; }),
      make ("poisson", "noise_cells", K::Double, 0, 100,
            "the finest octree cell is also at least this many estimated noise sigmas",
            [] (Parameters& p) -> double& { return p.poisson.noise_cells; }),
      make ("poisson", "auto_noise_spacing", K::Double, 0, 1000,
            "detect resamples without --poisson when the estimated noise exceeds this many spacings, 0 = never",
            [] (Parameters& p) -> double& { return p.poisson.auto_noise_spacing; }),
      make ("curvature", "radius_spacing", K::Double, 1.5, 100,
            "MLS quadric fit radius, in point spacings (h = sqrt(area per point))",
            [] (Parameters& p) -> double& { return p.curvature.radius_spacing; }),
      make ("creases", "threshold", K::Double, 0, inf,
            "|kmax| threshold in units of 1/diagonal, 0 = automatic from the curvature distribution",
            [] (Parameters& p) -> double& { return p.creases.threshold; }),
      make ("creases", "neighbour_radius_spacing", K::Double, 1.0, 20,
            "neighbourhood-graph radius of the crease stage, in point spacings",
            [] (Parameters& p) -> double& { return p.creases.neighbour_radius_spacing; }),
      make ("creases", "hysteresis", K::Double, 0.05, 1,
            "low threshold of the hysteresis as a fraction of the threshold: weaker points continue a line, 1 = off",
            [] (Parameters& p) -> double& { return p.creases.hysteresis; }),
      make ("creases", "tracing", K::Bool, 0, 1,
            "trace the crease lines along their crest (else thin the thresholded regions, the paper's erosion)",
            [] (Parameters& p) -> bool& { return p.creases.tracing; }),
      make ("creases", "borders", K::Bool, 0, 1,
            "add the surface's border lines (where the scanned surface ends) to the feature graph as lines of kind 0",
            [] (Parameters& p) -> bool& { return p.creases.borders; }),
      make ("creases", "border_angle_deg", K::Double, 60, 179,
            "a point is on a border when its neighbours within the curvature fit radius leave an angular gap above "
            "this (degrees)",
            [] (Parameters& p) -> double& { return p.creases.border_angle_deg; }),
      make ("graph", "min_edge_length_radii", K::Double, 0.5, 100,
            "spur edges shorter than this many crease-graph radii are pruned, short edges between crossings contracted",
            [] (Parameters& p) -> double& { return p.graph.min_edge_length_radii; }),
      make ("graph", "bridge_length_fit_radii", K::Double, 0, 100,
            "edges between crossings shorter than this many curvature fit radii are contracted (unresolved creases), "
            "0 = off",
            [] (Parameters& p) -> double& { return p.graph.bridge_length_fit_radii; }),
      make ("graph", "step_merge_fit_radii", K::Double, 0, 100,
            "ridge-only and valley-only nodes closer than this many curvature fit radii are merged (a step whose "
            "crease between them is unresolved), 0 = off",
            [] (Parameters& p) -> double& { return p.graph.step_merge_fit_radii; }),
      make ("graph", "corner_angle_deg", K::Double, 0, 180,
            "a crease line turning by more than this over two fit radii gets a node there, degrees, 0 = no corners",
            [] (Parameters& p) -> double& { return p.graph.corner_angle_deg; }),
      make ("matching", "max_length_ratio", K::Double, 1, 1000, "edges match only within this length ratio (paper: 3)",
            [] (Parameters& p) -> double& { return p.matching.max_length_ratio; }),
      make ("matching", "max_curvature_factor", K::Double, 1, 1000,
            "... and mean crease curvatures of one sign within this factor (paper: 3)",
            [] (Parameters& p) -> double& { return p.matching.max_curvature_factor; }),
      make ("matching", "max_degree_difference", K::Int, 0, 100,
            "... and end-node degrees within this difference (paper: 1)",
            [] (Parameters& p) -> int& { return p.matching.max_degree_difference; }),
      make ("matching", "max_angle_difference_deg", K::Double, 0, 180,
            "... and angles to matched neighbouring edges within this, degrees (paper: 10)",
            [] (Parameters& p) -> double& { return p.matching.max_angle_difference_deg; }),
      make ("matching", "over_segmentation", K::Bool, 0, 1, "skip degree-2 nodes of over-segmented edges (paper: yes)",
            [] (Parameters& p) -> bool& { return p.matching.over_segmentation; }),
      make ("matching", "min_elements", K::Int, 1, 100000, "graph elements a match needs at least (paper: 5)",
            [] (Parameters& p) -> int& { return p.matching.min_elements; }),
      make ("matching", "rounds", K::Int, 1, 1000000, "random seed edges per outer iteration (paper: 200)",
            [] (Parameters& p) -> int& { return p.matching.rounds; }),
      make ("matching", "outer_iterations", K::Int, 1, 1000000, "outer iterations of the matching (paper: 100)",
            [] (Parameters& p) -> int& { return p.matching.outer_iterations; }),
      make ("matching", "min_overlap", K::Double, 0, 1,
            "matches must cover this fraction of the largest match's edges (paper: 0.6)",
            [] (Parameters& p) -> double& { return p.matching.min_overlap; }),
      make ("matching", "min_complete_instances", K::Int, 2, 1000000,
            "complete instances, the reference counted, a group needs",
            [] (Parameters& p) -> int& { return p.matching.min_complete_instances; }),
      make ("matching", "max_groups", K::Int, 0, 1000000, "at most this many groups, 0 = no cap",
            [] (Parameters& p) -> int& { return p.matching.max_groups; }),
      make ("matching", "max_work", K::Double, 0, inf,
            "work budget of one group's search in elementary match tests (~0.1 us each), 0 = unlimited",
            [] (Parameters& p) -> double& { return p.matching.max_work; }),
      make ("matching", "max_total_work", K::Double, 0, inf, "work budget of all searches together, 0 = unlimited",
            [] (Parameters& p) -> double& { return p.matching.max_total_work; }),
      make ("subspace", "eigenvalue_threshold", K::Double, 0, 1,
            "keep PCA modes with eigenvalue >= this fraction of the largest (paper: 0.1)",
            [] (Parameters& p) -> double& { return p.subspace.eigenvalue_threshold; }),
      make ("subspace", "max_dimension", K::Int, -1, 1000000, "largest subspace dimension, -1 = no cap",
            [] (Parameters& p) -> int& { return p.subspace.max_dimension; }),
      make ("subspace", "sigma", K::Double, 1e-6, 10,
            "floor of sigma (sigma^2 I added in the Mahalanobis distance), per sample, relative to the model's RMS "
            "radius; sigma = max(floor, the complete instances' residual)",
            [] (Parameters& p) -> double& { return p.subspace.sigma; }),
      make ("subspace", "samples_per_edge", K::Int, 1, 10000, "arc-length samples per reference edge",
            [] (Parameters& p) -> int& { return p.subspace.samples_per_edge; }),
      make ("subspace", "align_turning", K::Bool, 0, 1,
            "samples along matched chains by their turning (curvature features correspond), false = plain arc length",
            [] (Parameters& p) -> bool& { return p.subspace.align_turning; }),
      make ("subspace", "truncation_radii", K::Double, 0.1, 1000,
            "truncation distance of the refinement ICP, in crease-graph radii",
            [] (Parameters& p) -> double& { return p.subspace.truncation_radii; }),
      make ("subspace", "max_iterations", K::Int, 0, 100000, "iterations of the refinement ICP",
            [] (Parameters& p) -> int& { return p.subspace.max_iterations; }),
      make ("subspace", "max_mahalanobis", K::Double, 0, inf,
            "partial matches are kept only with a Mahalanobis distance <= this (paper: 3)",
            [] (Parameters& p) -> double& { return p.subspace.max_mahalanobis; }),
      make ("subspace", "min_fitness", K::Double, 0, 1,
            "... and with this fraction of the model's samples near a crease point after the fit",
            [] (Parameters& p) -> double& { return p.subspace.min_fitness; }),
      make ("dense", "margin_radii", K::Double, 0, 100,
            "growth of an instance's enclosing prism around its matched crease lines, in crease-graph radii",
            [] (Parameters& p) -> double& { return p.dense.margin_radii; }),
      make ("dense", "depth_extension", K::Double, 0, 10,
            "prism height beyond the crease lines' height range, as a fraction of the outline's minimum width",
            [] (Parameters& p) -> double& { return p.dense.depth_extension; }),
      make ("dense", "grid_resolution", K::Int, 2, 256,
            "thin-plate warp grid cells along the reference region's longest side",
            [] (Parameters& p) -> int& { return p.dense.grid_resolution; }),
      make ("dense", "regularization", K::Double, 1e-9, 1e9, "lambda_r, weight of the warp's Hessian energy",
            [] (Parameters& p) -> double& { return p.dense.regularization; }),
      make ("dense", "boundary_weight", K::Double, 0, 1e9,
            "lambda_b, weight of the discrete matches as boundary constraints",
            [] (Parameters& p) -> double& { return p.dense.boundary_weight; }),
      make ("dense", "data_weight", K::Double, 0, 1e9,
            "final lambda_d, weight of the point-to-plane data term (annealed from 0)",
            [] (Parameters& p) -> double& { return p.dense.data_weight; }),
      make ("dense", "slide_iterations", K::Int, 0, 1000,
            "rounds of sliding the discrete matches along their crease edges to the thin-plate warp's "
            "prediction, 0 = arc-length correspondences",
            [] (Parameters& p) -> int& { return p.dense.slide_iterations; }),
      make ("dense", "model_boundary", K::Bool, 0, 1,
            "boundary constraints = the crease samples as the discrete model reconstructs them, snapped onto the "
            "instance's crease lines (false = raw samples)",
            [] (Parameters& p) -> bool& { return p.dense.model_boundary; }),
      make ("dense", "drop_nested", K::Bool, 0, 1,
            "drop a group most of whose instances lie inside instances of a group found before it",
            [] (Parameters& p) -> bool& { return p.dense.drop_nested; }),
      make ("dense", "iterations", K::Int, 1, 1000, "outer iterations of the warp, the first with lambda_d = 0",
            [] (Parameters& p) -> int& { return p.dense.iterations; }),
      make ("dense", "truncation_radii", K::Double, 0, 1000,
            "closest points farther than this many crease-graph radii are ignored by the warp's data term, "
            "0 = 5 % of the reference region's diagonal",
            [] (Parameters& p) -> double& { return p.dense.truncation_radii; }),
      make (
          "seeds", "descriptor_radius_fraction", K::Double, 1e-3, 10,
          "descriptor ball radius R, as a fraction of the shortest distance between two clicked points of one example",
          [] (Parameters& p) -> double& { return p.seeds.descriptor_radius_fraction; }),
      make ("seeds", "min_descriptor_radius_spacing", K::Double, 1, 1000, "... but at least this many point spacings",
            [] (Parameters& p) -> double& { return p.seeds.min_descriptor_radius_spacing; }),
      make ("seeds", "sample_spacing_fraction", K::Double, 0, 1,
            "spacing of the subsample the descriptors and geodesics run on, as a fraction of R (0 = all points)",
            [] (Parameters& p) -> double& { return p.seeds.sample_spacing_fraction; }),
      make ("seeds", "click_radius_fraction", K::Double, 0, 1,
            "points within this fraction of R of a click enter its feature type's descriptor model",
            [] (Parameters& p) -> double& { return p.seeds.click_radius_fraction; }),
      make ("seeds", "sigma_scale", K::Double, 1e-3, 1e3,
            "sigma_descr as a multiple of the clicked examples' RMS descriptor spread",
            [] (Parameters& p) -> double& { return p.seeds.sigma_scale; }),
      make ("seeds", "max_mahalanobis", K::Double, 0, inf,
            "candidate feature points: Mahalanobis distance to a clicked type's model at most this (paper: 3)",
            [] (Parameters& p) -> double& { return p.seeds.max_mahalanobis; }),
      make ("seeds", "suppression_fraction", K::Double, 0, 10,
            "non-maximum suppression radius among the candidates, as a fraction of R",
            [] (Parameters& p) -> double& { return p.seeds.suppression_fraction; }),
      make ("seeds", "max_missing_fraction", K::Double, 0, 1,
            "a match may miss at most this fraction of the clicked pattern's points (then it is partial)",
            [] (Parameters& p) -> double& { return p.seeds.max_missing_fraction; }),
      make (
          "seeds", "min_region_correlation", K::Double, -1, 1,
          "a match's region image must correlate with the examples' mean at least this fraction of their own agreement",
          [] (Parameters& p) -> double& { return p.seeds.min_region_correlation; }),
      make ("seeds", "refine", K::Bool, 0, 1,
            "move each match's corners (shift and stretch in their plane) to where its region correlates best",
            [] (Parameters& p) -> bool& { return p.seeds.refine; }),
      make ("denoise", "radius_spacing", K::Double, 0.5, 1000,
            "MLS radius of the denoising: at least this many mean point spacings ...",
            [] (Parameters& p) -> double& { return p.denoise.radius_spacing; }),
      make ("denoise", "radius_noise", K::Double, 0, 1000, "... and at least this many estimated noise sigma",
            [] (Parameters& p) -> double& { return p.denoise.radius_noise; }),
      make ("denoise", "polynomial_order", K::Int, 0, 4, "order of the MLS polynomial",
            [] (Parameters& p) -> int& { return p.denoise.polynomial_order; }),
      make ("denoise", "map_neighbours", K::Int, 3, 100000,
            "neighbours of each point's local rigid map between its instance and the reference",
            [] (Parameters& p) -> int& { return p.denoise.map_neighbours; }),
      make ("denoise", "max_residual_ratio", K::Double, 0, 1000,
            "an instance farther (RMS) from the pooled surface than this many noise sigma is smoothed by plain MLS; "
            "0 = pool every instance",
            [] (Parameters& p) -> double& { return p.denoise.max_residual_ratio; }),
      make ("denoise", "local", K::Bool, 0, 1, "also smooth the points outside the instances by plain MLS",
            [] (Parameters& p) -> bool& { return p.denoise.local; }),
      make ("complete", "hole_spacing", K::Double, 0.1, 1000,
            "a point of an instance's fitted model is missing when no input point is within this many spacings",
            [] (Parameters& p) -> double& { return p.complete.hole_spacing; }),
      make ("complete", "min_missing_fraction", K::Double, 0, 1,
            "complete an instance only when at least this fraction of its model's points is missing",
            [] (Parameters& p) -> double& { return p.complete.min_missing_fraction; }),
      make ("complete", "map_grid_cells", K::Int, 1, 64,
            "grid cells along an instance's longest side of the smooth map between instances",
            [] (Parameters& p) -> int& { return p.complete.map_grid_cells; }),
  };
  return t;
}

nlohmann::ordered_json
valueOf (const Descriptor& d, const Parameters& p)
{
  void* ref = d.ref (const_cast<Parameters&> (p));
  switch (d.kind) {
  case Descriptor::Kind::Int:
    return nlohmann::ordered_json (*static_cast<int*> (ref));
  case Descriptor::Kind::Double:
    return nlohmann::ordered_json (*static_cast<double*> (ref));
  case Descriptor::Kind::Bool:
    return nlohmann::ordered_json (*static_cast<bool*> (ref));
  }
  return nlohmann::ordered_json ();
}

std::string
rangeText (const Descriptor& d)
{
  return "[" + json::formatNumber (d.min) + ", " +
         (std::isinf (d.max) ? std::string ("inf") : json::formatNumber (d.max)) + "]";
}

void
checkRange (const Descriptor& d, double v)
{
  if (!(v >= d.min && v <= d.max))
    throw ParameterError (d.name () + ": value " + json::formatNumber (v) + " is out of range " + rangeText (d));
}
} // namespace

void
Parameters::apply (const nlohmann::ordered_json& config)
{
  if (!config.is_object ())
    throw ParameterError ("the configuration must be a JSON object of groups");
  const auto& t = table ();
  for (const auto& group : config.items ()) {
    const std::string& group_name = group.key ();
    bool group_known = false;
    for (const auto& d : t)
      group_known = group_known || d.group == group_name;
    if (!group_known)
      throw ParameterError ("unknown parameter group '" + group_name + "'");
    if (!group.value ().is_object ())
      throw ParameterError (group_name + ": expected an object of parameters");
    for (const auto& item : group.value ().items ()) {
      const Descriptor* found = nullptr;
      for (const auto& d : t)
        if (d.group == group_name && d.key == item.key ())
          found = &d;
      if (!found)
        throw ParameterError ("unknown parameter '" + group_name + "." + item.key () + "'");
      const Descriptor& d = *found;
      const nlohmann::ordered_json& v = item.value ();
      void* ref = d.ref (*this);
      switch (d.kind) {
      case Descriptor::Kind::Bool:
        if (!v.is_boolean ())
          throw ParameterError (d.name () + ": expected true or false");
        *static_cast<bool*> (ref) = v.get<bool> ();
        break;
      case Descriptor::Kind::Int: {
        // An integer, or a double with an integral value (3.0, 1e2); the range check
        // and the conversion go through the double as they always did.
        const double number = v.is_number () ? v.get<double> () : 0.0;
        if (!v.is_number () || std::floor (number) != number)
          throw ParameterError (d.name () + ": expected an integer");
        checkRange (d, number);
        *static_cast<int*> (ref) = static_cast<int> (number);
        break;
      }
      case Descriptor::Kind::Double:
        if (!v.is_number ())
          throw ParameterError (d.name () + ": expected a number");
        checkRange (d, v.get<double> ());
        *static_cast<double*> (ref) = v.get<double> ();
        break;
      }
    }
  }
}

void
Parameters::loadFile (const std::string& path)
{
  const nlohmann::ordered_json v = json::parseFile (path);
  try {
    apply (v);
  }
  catch (const ParameterError& e) {
    throw ParameterError (path + ": " + e.what ());
  }
}

nlohmann::ordered_json
Parameters::toJson () const
{
  nlohmann::ordered_json out = nlohmann::ordered_json::object ();
  for (const auto& d : table ())
    out[d.group][d.key] = valueOf (d, *this);
  return out;
}

void
Parameters::validate () const
{
  for (const auto& d : table ())
    if (d.kind != Descriptor::Kind::Bool)
      checkRange (d, valueOf (d, *this).get<double> ());
}

void
Parameters::describe (
    const std::function<void (const std::string&, const std::string&, const nlohmann::ordered_json&)>& visit) const
{
  for (const auto& d : table ())
    visit (d.name (), d.doc + (d.kind == Descriptor::Kind::Bool ? "" : ", range " + rangeText (d)), valueOf (d, *this));
}

} // namespace pcl_subsym
