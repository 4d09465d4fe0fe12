/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The parameter set of the pipeline: one place that holds every value the orchestrating
 * class and the tools use, with the paper's values as defaults and lengths expressed
 * relative to the input's scale (multiples of the mean point spacing or fractions of the
 * bounding-box diagonal), so the same defaults work on millimetres and on metres.
 *
 * PCL users who drive single classes set absolute values through the classes' setters;
 * this struct is the Open3D-style "parameters with defaults" view the tools fill from JSON.
 */
#pragma once

#include <pcl_subsym/io/json.h>

#include <functional>
#include <stdexcept>
#include <string>

namespace pcl_subsym
{

/** \brief An unknown parameter name, a value of the wrong type, or a value out of
  * range. what() names the parameter (and the file, when read from one). */
class ParameterError : public std::runtime_error
{
public:
  explicit ParameterError (const std::string& what) : std::runtime_error (what) {}
};

/** \brief Scale figures of a cloud, the units of the scale-relative defaults. */
struct ScaleInfo
{
  /** \brief Length of the axis-aligned bounding box diagonal. */
  double diagonal = 0.0;
  /** \brief Longest side of the axis-aligned bounding box. */
  double longest_side = 0.0;
  /** \brief Mean distance of a point to its nearest neighbour. */
  double spacing = 0.0;
};

/** \brief Every tunable value of the pipeline, grouped by stage.
  *
  * JSON form: one object per group, e.g. `{ "curvature": { "radius_spacing": 5 } }`.
  * A configuration file may set any subset; unknown groups or keys, wrong types and
  * out-of-range values are rejected by name (ParameterError).
  */
struct Parameters
{
  /** \brief General settings. */
  struct General
  {
    /** \brief Seed of every random choice (same seed, same result). */
    int seed = 1;
    /** \brief Worker threads; 0 = all cores. */
    int threads = 0;
  } general;

  /** \brief Stage 0: loading and normal estimation (when the file has no normals). */
  struct Normals
  {
    /** \brief Neighbours for pcl::NormalEstimationOMP. */
    int k = 16;
    /** \brief Re-estimate normals even when the file has them. */
    bool recompute = false;
  } normals;

  /** \brief Stage 2: signed principal curvature (MLS quadric fit, §4.1 [DB02]). */
  struct Curvature
  {
    /** \brief Fit radius in mean point spacings. */
    double radius_spacing = 4.0;
  } curvature;

  /** \brief Stage 3: crease segmentation (threshold on |kmax| and thinning, §4.1). */
  struct Creases
  {
    /** \brief |kmax| threshold in units of 1/diagonal; 0 = automatic from the
      * curvature distribution. */
    double threshold = 0.0;
    /** \brief Neighbourhood-graph radius for region growing and erosion, in mean
      * nearest-neighbour spacings. 2.7 is about two grid spacings of an evenly sampled
      * surface (~12 neighbours); thinning breaks lines below ~2. */
    double neighbour_radius_spacing = 2.7;
  } creases;

  /** \brief Stage 4: feature graph. */
  struct Graph
  {
    /** \brief Spur edges shorter than this many crease-graph radii
      * (creases.neighbour_radius_spacing x spacing) are pruned, short edges between
      * crossings contracted. */
    double min_edge_length_radii = 2.0;
  } graph;

  /** \brief Read a configuration file and apply it on top of the current values.
    * \throws ParameterError naming the file and the key; json::Error on bad syntax. */
  void
  loadFile (const std::string& path);

  /** \brief Apply a JSON object on top of the current values.
    * \throws ParameterError naming the key ("curvature.radius_spacing: …"). */
  void
  apply (const json::Value& config);

  /** \brief All values, grouped, as JSON (what --print-config prints). */
  json::Value
  toJson () const;

  /** \brief Check every value against its range; throws ParameterError. */
  void
  validate () const;

  /** \brief Visit each parameter: (group.key, doc, value as JSON). For help texts. */
  void
  describe (const std::function<void (const std::string& name, const std::string& doc,
                                      const json::Value& value)>& visit) const;
};

} // namespace pcl_subsym
