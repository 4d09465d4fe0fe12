/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The start of stage 6 (Berner et al. 2011, §4.1, "Building a discrete subspace model"):
 * corresponding points on every instance of a matched group, the input of
 * SubspaceModel::build.
 *
 *   alignChainsByTurning        where a point of one crease chain lies on a matched chain,
 *                               by the turning of the curves;
 *   computeArcLengthSamples     corresponding points of every instance of a group (3×n
 *                               shapes, and pcl::Correspondences between crease points);
 *   referenceSymmetries         the symmetries of a group's reference subgraph, as
 *                               permutations of the sample columns;
 *   alignToReferenceSymmetries  every instance's samples composed with the symmetry that
 *                               fits the reference best, so that mirror-symmetric parts
 *                               correspond the same way round.
 *
 * Only GraphMatching's result and the FeatureGraph are used.
 */
#pragma once

#include <pcl_subsym/features/feature_graph.h>
#include <pcl_subsym/matching/graph_matching.h>

#include <pcl/correspondence.h>

#include <Eigen/Core>

#include <cstddef>
#include <vector>

namespace pcl_subsym
{

/** \brief Options of alignChainsByTurning. */
struct TurningAlignment
{
  /** \brief Samples of the source chain the map is computed at (the target chain gets
    * resolution times as many, so the map's resolution is 1/((source_samples - 1) ·
    * resolution) of the target's length). */
  int source_samples = 65;
  int resolution = 8;
  /** \brief Tangents are chords over ± this fraction of the chain's length. */
  double smoothing = 0.03;
  /** \brief Length at each end of a chain whose turning is ignored (crease polylines
    * hook into their nodes' corners over about the curvature fit radius); at least two
    * smoothing widths, at most a quarter of the chain. Absolute units; 0 = two smoothing
    * widths only. */
  double end_margin = 0.0;
  /** \brief Chains whose tangent turns less than this (degrees, net or over its range,
    * either of the two) keep arc length. */
  double min_turning_deg = 20.0;
  /** \brief Weight of the squared deviation of the local stretch from the uniform one,
    * against the L1 difference of the tangent angles (radians). */
  double stretch_weight = 0.3;
  /** \brief Largest local stretch, as a multiple of the uniform one. */
  double max_stretch = 3.0;
};

/** \brief A monotone map of normalised chain parameters, source → target, piecewise
  * linear through (source[k], target[k]); empty = the identity. */
struct ChainParameterMap
{
  std::vector<double> source;
  std::vector<double> target;
  double
  operator() (double sigma) const;
};

/** \brief Where a point of one chain lies on a matched chain, by the turning of the
  * curves instead of by arc length alone.
  *
  * Normalised arc length puts corresponding points in the wrong place when the parts of
  * a chain stretch differently: an arched window's outline is one chain (the straight
  * sides are tangent to the arch), and on a taller window of the same width the spring
  * points are not at the same fraction of the length. Each chain's turning function
  * θ(σ) (the tangent's angle against the chain's end-to-end chord, in its least-squares
  * plane; see TurningAlignment for the smoothing and the ends) is the same at the same
  * place on both curves wherever they turn (the spring points, equal angles along the
  * arch); where they run straight it is constant and the map stretches uniformly. The
  * monotone map m, chain ends fixed, minimises Σ |θs(σ) − θt(m(σ))| + stretch_weight ·
  * Σ (m'(σ) / m̄' − 1)² by dynamic programming: the elastic curve matching of
  * Sebastian, Klein and Kimia (2003) with the tangent angle as the only attribute (L1,
  * so that a turning feature is aligned fully rather than in part). On straight chains,
  * or on chains that are similar copies (arcs, circles, scaled outlines), it reduces to
  * the paper's arc length (§4.1). Cost O(source_samples² · resolution² · max_stretch).
  * \return the map, or the identity (empty) when either chain turns less than
  * params.min_turning_deg, or turns both ways with no net turning to orient it by. */
ChainParameterMap
alignChainsByTurning (const FeatureGraph& graph, const std::vector<OrientedEdge>& source,
                      const std::vector<OrientedEdge>& target, const TurningAlignment& params = {});

/** \brief Options of computeArcLengthSamples. */
struct ArcLengthParameters
{
  /** \brief Place points along matched chains by alignChainsByTurning instead of by
    * normalised arc length alone (false = the paper's plain arc length). */
  bool align_turning = true;
  TurningAlignment turning;
  /** \brief Samples per reference edge (interior points at arc length j/(n+1),
    * j = 1…n, of the normalised parameter). */
  int samples_per_edge = 16;
  /** \brief When > 0, a reference edge of length l gets max(min_samples,
    * round(l / sample_spacing)) samples instead (absolute units). */
  float sample_spacing = 0.0f;
  /** \brief Lower bound of samples per edge when sample_spacing is used. */
  int min_samples = 2;
  /** \brief Also one column per source node (its image in each instance). */
  bool include_nodes = true;
  /** \brief Include partial instances; their uncovered columns are NaN. */
  bool include_partial = false;
};

/** \brief Corresponding points of every instance of a group, by normalised arc length.
  *
  * Columns are aligned across shapes: first the source nodes (sorted, if include_nodes),
  * then for every source edge (sorted) its samples from its source node to its target
  * node. */
struct ArcLengthSamples
{
  /** \brief Which instance each shape is: -1 the reference, i ≥ 0 group.instances[i]. */
  std::vector<int> instances;
  /** \brief One 3×n shape per instance (reference first): column j of every shape are
    * corresponding points. Input for SubspaceModel::build. */
  std::vector<Eigen::Matrix3Xd> shapes;
  /** \brief Per column: the source edge and normalised parameter in (0, 1) along it
    * (source → target), or -1 / node columns. */
  std::vector<int> column_edge;
  std::vector<float> column_parameter;
  /** \brief Per column: the source node, or -1 for edge samples. */
  std::vector<int> column_node;
  /** \brief Per shape: (reference crease point index → instance crease point index,
    * Euclidean distance of the two) for every polyline point of the source edges
    * (interior points, then the nodes), the instance point being the polyline point
    * nearest to the arc-length image. Points with index -1 are left out. The reference's
    * list is the identity. */
  std::vector<pcl::Correspondences> correspondences;
};

/** \brief Sample corresponding points on the instances of a group by arc length:
  * every element's source and target chains are parametrised by arc length normalised
  * to unit total length (respecting the walking direction, so reversed edges and
  * concatenated over-segmented chains are handled); points at equal parameter
  * correspond.
  * \param[in] graph the graph the group was computed on
  * \param[in] group the group
  * \param[in] params sampling options
  * \param[out] samples the shapes and correspondences (cleared on failure)
  * \return false when the group does not fit the graph (ids out of range) or params are
  * invalid.
  * \note Berner et al. 2011, §4.1 ("Building a discrete subspace model": "a simple
  * arclength parametrization ... normalized to overall unit length").
  */
bool
computeArcLengthSamples (const FeatureGraph& graph, const GraphMatchGroup& group, const ArcLengthParameters& params,
                         ArcLengthSamples& samples);

/** \brief Symmetries of a group's reference subgraph, as permutations of its sample
  * columns: every bijection of the source edges onto themselves (with a consistent,
  * injective node map) that keeps each edge's kind and its length within
  * max_length_ratio. perm[c] is the column that takes the place of column c. The identity
  * comes first.
  *
  * A graph match is unique only up to these: a window's left-right mirror maps its crease
  * graph onto itself, and the matcher may return either map for any instance.
  * \param[in] graph, group, samples the group and its samples (computeArcLengthSamples)
  * \param[in] max_length_ratio the matching's length rule (GraphMatchingParameters)
  * \param[in] max_count, max_steps at most this many permutations, backtracking steps */
std::vector<std::vector<int>>
referenceSymmetries (const FeatureGraph& graph, const GraphMatchGroup& group, const ArcLengthSamples& samples,
                     double max_length_ratio, std::size_t max_count = 64, long max_steps = 200000);

/** \brief What alignToReferenceSymmetries did. */
struct ReferenceSymmetryAlignment
{
  /** \brief Symmetries of the reference subgraph, the identity counted. */
  int symmetries = 1;
  /** \brief Instances whose samples were composed with a symmetry other than the
    * identity. */
  int rematched = 0;
};

/** \brief Compose every instance's samples (shapes 1…) with the reference symmetry
  * (referenceSymmetries) that fits the reference (shape 0) best rigidly.
  *
  * Symmetries whose RMS rigid residual is within 1.5× of the best are taken as equally
  * good (an exact symmetry of the shape — a key's 180° turn, a near-square key's 90° —
  * fits as well as the identity up to the instances' own variation); of those, the one
  * with the smallest rotation relative to the reference wins, so that parts placed in one
  * orientation (windows, keys) correspond in that orientation instead of in whichever
  * turn the matcher happened to find. Columns that are NaN (partial instances) are left
  * out of the fits. pcl_subsym_detect does this before building each group's model; a
  * subspace model built without it mixes a part with its mirror image and gets a
  * dimension too many.
  * \param[in] graph, group the group
  * \param[in,out] samples its samples; the shapes are permuted in place (correspondences
  * are left as they are)
  * \param[in] max_length_ratio the matching's length rule */
ReferenceSymmetryAlignment
alignToReferenceSymmetries (const FeatureGraph& graph, const GraphMatchGroup& group, ArcLengthSamples& samples,
                            double max_length_ratio);

} // namespace pcl_subsym
