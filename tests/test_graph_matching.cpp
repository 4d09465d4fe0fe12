/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Tests of GraphMatching (Berner et al. 2011, §4.1) and computeArcLengthSamples on
 * hand-made feature graphs (tests/graph_fixtures.h) with exact expected answers:
 * a 12-window facade with distractors, a missing edge, an over-segmented edge,
 * determinism (seed, thread count, work budget), rotation invariance, and arc-length
 * correspondences that must follow the known affine maps between the instances.
 */
#include <pcl_subsym/matching/graph_matching.h>
#include <pcl_subsym/subspace/discrete_samples.h>

#include "graph_fixtures.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace
{

using namespace pcl_subsym;
using namespace pcl_subsym::test;

FeatureGraph::ConstPtr
share (const FeatureGraph& g)
{
  return (std::make_shared<const FeatureGraph> (g));
}

GraphMatchingResult
runMatching (const FeatureGraph& g, GraphMatchingParameters p = GraphMatchingParameters ())
{
  GraphMatching gm;
  gm.setInputGraph (share (g));
  gm.setParameters (p);
  GraphMatchingResult r;
  EXPECT_TRUE (gm.compute (r));
  return (r);
}

/** \brief Everything in a result, for exact comparisons. */
std::string
serialize (const GraphMatchingResult& r)
{
  std::ostringstream s;
  s.precision (17);
  auto inst = [&s] (const GraphInstance& x) {
    s << " [" << x.covered_edges << ' ' << x.complete << ' ' << x.deviation << ' ' << x.cost << ' '
      << x.seed_target_edge << ' ' << x.seed_reversed << " |";
    for (const auto& el : x.elements) {
      s << " (";
      for (const auto& o : el.source)
        s << o.edge << (o.reversed ? "r" : "f") << ' ';
      s << "->";
      for (const auto& o : el.target)
        s << ' ' << o.edge << (o.reversed ? "r" : "f");
      s << ')';
    }
    s << " |";
    for (const auto& n : x.nodes)
      s << ' ' << n.first << ':' << n.second;
    s << ']';
  };
  for (const auto& g : r.groups) {
    s << "group " << g.score << ' ' << g.num_complete << ' ' << g.seed_edge << ' ' << g.outer_iteration << ' '
      << g.round << ' ' << g.seeds_evaluated << ' ' << g.work << '\n';
    inst (g.reference);
    for (const auto& x : g.instances)
      inst (x);
    s << '\n';
  }
  const auto& st = r.statistics;
  s << st.searches << ' ' << st.rounds << ' ' << st.seeds_evaluated << ' ' << st.growths << ' ' << st.work << ' '
    << st.budget_exhausted << ' ' << st.candidate_pairs;
  return (s.str ());
}

Eigen::Matrix3f
identity3 ()
{
  return (Eigen::Matrix3f::Identity ());
}

/** \brief The window of every instance of a group (reference first); -1 for a mixed or
  * foreign instance. */
int
windowOfInstance (const Facade& f, const GraphInstance& x)
{
  int w = -2;
  for (const int e : x.edges) {
    const int we = f.window_of[e];
    if (w == -2)
      w = we;
    else if (w != we)
      return (-1);
  }
  return (w == -2 ? -1 : w);
}

/** \brief Checks shared by the facade tests: every edge of the group belongs to a window,
  * each instance to exactly one window, windows are used once, roles are preserved
  * (source role r → target role r, no mirror). */
void
checkFacadeGroup (const Facade& f, const GraphMatchGroup& g, bool check_roles = true)
{
  std::set<int> used_windows;
  const int ref_window = windowOfInstance (f, g.reference);
  ASSERT_GE (ref_window, 0);
  used_windows.insert (ref_window);
  for (const auto& x : g.instances) {
    const int w = windowOfInstance (f, x);
    ASSERT_GE (w, 0) << "instance mixes windows or uses a distractor edge";
    EXPECT_TRUE (used_windows.insert (w).second) << "window " << w << " used twice";
    for (const int e : x.edges)
      EXPECT_TRUE (std::find (f.distractor_edges.begin (), f.distractor_edges.end (), e) == f.distractor_edges.end ());
    if (!check_roles)
      continue;
    for (const auto& el : x.elements) {
      // Single edges: same role; chains: the sill halves ↔ the sill.
      auto role = [&f] (int e) {
        const int r = f.role_of[e];
        return (r == kSill2 ? static_cast<int> (kSill) : r);
      };
      EXPECT_EQ (role (el.source.front ().edge), role (el.target.front ().edge));
      EXPECT_EQ (role (el.source.back ().edge), role (el.target.back ().edge));
      EXPECT_EQ (el.source.front ().reversed, el.target.front ().reversed);
    }
  }
}

// ------------------------------------------------------------------------------------
TEST (GraphMatching, TwelveWindowsOneCompleteGroup)
{
  const Facade f = makeFacade (
      12, 4, [] (int) { return (WindowOptions ()); }, [] (int) { return (identity3 ()); });
  const GraphMatchingResult r = runMatching (f.builder.graph);
  ASSERT_EQ (r.groups.size (), 1u);
  const GraphMatchGroup& g = r.groups[0];
  EXPECT_EQ (g.source_edges.size (), 7u);
  EXPECT_EQ (g.num_complete, 12);
  EXPECT_DOUBLE_EQ (g.score, 12.0 * 7.0);
  ASSERT_EQ (g.instances.size (), 11u);
  for (const auto& x : g.instances) {
    EXPECT_TRUE (x.complete);
    EXPECT_EQ (x.covered_edges, 7);
    EXPECT_EQ (x.edges.size (), 7u);
    EXPECT_EQ (x.nodes.size (), 6u);
  }
  checkFacadeGroup (f, g);
  // All 84 window edges are used, no distractor.
  std::set<int> all (g.source_edges.begin (), g.source_edges.end ());
  for (const auto& x : g.instances)
    all.insert (x.edges.begin (), x.edges.end ());
  EXPECT_EQ (all.size (), 84u);
  EXPECT_FALSE (r.statistics.budget_exhausted);
}

/** A moulding: two rails 0.05 apart, 10 long, broken every 0.5 and tied by rungs (the
  * ladder a wide band of constant curvature thins into). Every piece of it matches every
  * other, so without the slice test the matching reports pieces of it as a group. */
TEST (GraphMatching, SlicesOfAnExtrusionAreNotAGroup)
{
  GraphBuilder b;
  std::vector<int> low, high;
  for (int k = 0; k <= 20; ++k) {
    low.push_back (b.addNode (Eigen::Vector3f (0.5f * k, 0.0f, 0.0f)));
    high.push_back (b.addNode (Eigen::Vector3f (0.5f * k, 0.05f, 0.0f)));
  }
  const Eigen::Affine3f I = Eigen::Affine3f::Identity ();
  for (int k = 0; k <= 20; ++k) {
    b.addEdge (low[k], high[k], -1, -3.0f,
               segmentPoints (b.graph.nodes[low[k]].position, b.graph.nodes[high[k]].position, I, 0.01f));
    if (k < 20)
      for (const auto* rail : {&low, &high})
        b.addEdge (
            (*rail)[k], (*rail)[k + 1], -1, -3.0f,
            segmentPoints (b.graph.nodes[(*rail)[k]].position, b.graph.nodes[(*rail)[k + 1]].position, I, 0.01f));
  }
  b.finish ();
  GraphMatchingParameters p;
  p.min_complete_instances = 2; // the matcher's minimum: any two slices would do
  const GraphMatchingResult r = runMatching (b.graph, p);
  EXPECT_TRUE (r.groups.empty ()) << r.groups.size () << " groups";
  EXPECT_GE (r.statistics.rejected_slices, 1);

  // Twelve equal windows in rows at a regular pitch are bounded parts: a shift by a whole
  // number of pitches may put a pattern onto its neighbours, but not both shifts, and
  // their sides move off; they stay one group.
  const Facade f = makeFacade (
      12, 4, [] (int) { return (WindowOptions ()); }, [] (int) { return (identity3 ()); });
  const GraphMatchingResult w = runMatching (f.builder.graph);
  ASSERT_EQ (w.groups.size (), 1u);
  EXPECT_EQ (w.statistics.rejected_slices, 0);
}

TEST (GraphMatching, MissingEdgeGivesOneIncompleteInstance)
{
  const int missing = 5;
  const Facade f = makeFacade (
      12, 4,
      [missing] (int i) {
        WindowOptions o;
        o.spur = i != missing;
        return (o);
      },
      [] (int) { return (identity3 ()); });
  const GraphMatchingResult r = runMatching (f.builder.graph);
  ASSERT_EQ (r.groups.size (), 1u);
  const GraphMatchGroup& g = r.groups[0];
  EXPECT_EQ (g.source_edges.size (), 7u);
  EXPECT_EQ (g.num_complete, 11);
  ASSERT_EQ (g.instances.size (), 11u);
  EXPECT_NE (windowOfInstance (f, g.reference), missing);
  int incomplete = 0;
  for (const auto& x : g.instances) {
    if (x.complete)
      continue;
    ++incomplete;
    EXPECT_EQ (windowOfInstance (f, x), missing);
    EXPECT_LT (x.covered_edges, 7);
    EXPECT_GE (x.covered_edges, 5); // ≥ 60 % of 7
  }
  EXPECT_EQ (incomplete, 1);
  checkFacadeGroup (f, g);
}

TEST (GraphMatching, OverSegmentedEdgeStillComplete)
{
  const int split = 3;
  auto options = [split] (int i) {
    WindowOptions o;
    o.split_sill = i == split;
    o.split_at = 0.45f;
    return (o);
  };
  const Facade f = makeFacade (12, 4, options, [] (int) { return (identity3 ()); });
  const GraphMatchingResult r = runMatching (f.builder.graph);
  ASSERT_EQ (r.groups.size (), 1u);
  const GraphMatchGroup& g = r.groups[0];
  EXPECT_EQ (g.num_complete, 12);
  ASSERT_EQ (g.instances.size (), 11u);
  for (const auto& x : g.instances)
    EXPECT_TRUE (x.complete);
  checkFacadeGroup (f, g);
  std::set<int> all (g.source_edges.begin (), g.source_edges.end ());
  for (const auto& x : g.instances)
    all.insert (x.edges.begin (), x.edges.end ());
  EXPECT_EQ (all.size (), 85u);
  // The split sill is matched as a chain of two edges against one sill.
  int chains = 0;
  for (const auto& x : g.instances)
    for (const auto& el : x.elements)
      if (el.source.size () + el.target.size () == 3) {
        ++chains;
        const std::vector<GraphEdgePair> pairs = edgePairs (f.builder.graph, x);
        int from_chain = 0;
        for (const auto& pr : pairs)
          from_chain += (pr.source == el.source.front ().edge || pr.source == el.source.back ().edge) ? 1 : 0;
        EXPECT_EQ (from_chain, 2);
      }
  // Segment units: the split window scores like the others, as reference or as target.
  EXPECT_DOUBLE_EQ (g.score, 12.0 * 7.0);
  const bool reference_split = windowOfInstance (f, g.reference) == split;
  EXPECT_EQ (g.source_edges.size (), reference_split ? 8u : 7u);
  EXPECT_EQ (chains, reference_split ? 11 : 1);

  // Arc-length samples across the chain: straight edges and nodes (the skipped node
  // too) follow the affine maps between the windows exactly; no NaN.
  {
    ArcLengthSamples s;
    ASSERT_TRUE (computeArcLengthSamples (f.builder.graph, g, ArcLengthParameters (), s));
    ASSERT_EQ (s.shapes.size (), 12u);
    const int ref = windowOfInstance (f, g.reference);
    const Eigen::Affine3d Fref = f.windows[ref].transform.cast<double> ();
    for (std::size_t i = 0; i < s.shapes.size (); ++i) {
      EXPECT_TRUE (s.shapes[i].allFinite ());
      const GraphInstance& x = s.instances[i] < 0 ? g.reference : g.instances[s.instances[i]];
      const int w = windowOfInstance (f, x);
      const Eigen::Affine3d M = f.windows[w].transform.cast<double> () * Fref.inverse ();
      double worst = 0.0;
      for (std::size_t c = 0; c < s.column_edge.size (); ++c) {
        const int e = s.column_edge[c];
        const int r = e >= 0 ? f.role_of[e] : -1;
        if (e >= 0 && (r == kArch1 || r == kArch2))
          continue; // arcs under non-uniform scaling are not arc-length preserving
        worst = std::max (worst,
                          (M * Eigen::Vector3d (s.shapes[0].col (c)) - Eigen::Vector3d (s.shapes[i].col (c))).norm ());
      }
      EXPECT_LT (worst, 1e-4) << "shape " << i;
    }
  }

  // Without over-segmentation handling the split window cannot be complete.
  GraphMatchingParameters p;
  p.over_segmentation = false;
  const GraphMatchingResult r2 = runMatching (f.builder.graph, p);
  ASSERT_GE (r2.groups.size (), 1u);
  EXPECT_EQ (r2.groups[0].num_complete, 11);
  for (const auto& x : r2.groups[0].instances) {
    if (windowOfInstance (f, x) == split) {
      EXPECT_FALSE (x.complete);
    }
  }
}

TEST (GraphMatching, TargetSideChainInGrowMatch)
{
  // A normal window grown onto the split one: the sill maps onto the two halves.
  auto options = [] (int i) {
    WindowOptions o;
    o.split_sill = i == 1;
    o.split_at = 0.4f;
    return (o);
  };
  const Facade f = makeFacade (
      2, 2, options, [] (int) { return (identity3 ()); }, false);
  GraphMatching gm;
  gm.setInputGraph (share (f.builder.graph));
  GraphInstance x;
  std::vector<int> src;
  ASSERT_TRUE (gm.growMatch (f.windows[0].role_edge[kRight], f.windows[1].role_edge[kRight], false, x, &src));
  EXPECT_EQ (x.covered_edges, 7);
  EXPECT_EQ (src.size (), 7u);
  EXPECT_EQ (x.edges.size (), 8u);
  bool found = false;
  for (const auto& el : x.elements)
    if (el.source.front ().edge == f.windows[0].role_edge[kSill]) {
      found = true;
      ASSERT_EQ (el.source.size (), 1u);
      ASSERT_EQ (el.target.size (), 2u);
      EXPECT_EQ (el.target[0].edge, f.windows[1].role_edge[kSill]);
      EXPECT_EQ (el.target[1].edge, f.windows[1].role_edge[kSill2]);
      EXPECT_FALSE (el.target[0].reversed);
      EXPECT_FALSE (el.target[1].reversed);
    }
  EXPECT_TRUE (found);
  // The skipped node is not in the node map: 6 nodes mapped.
  EXPECT_EQ (x.nodes.size (), 6u);

  // Mirrored growth (left → right reversed) is also a valid, complete match.
  GraphInstance y;
  ASSERT_TRUE (gm.growMatch (f.windows[0].role_edge[kLeft], f.windows[1].role_edge[kRight], true, y));
  EXPECT_EQ (y.covered_edges, 7);
  EXPECT_GT (y.cost, x.cost); // the rotation preference favours the straight match

  // Incompatible seed pair (sill valley vs lintel ridge).
  GraphInstance z;
  EXPECT_FALSE (gm.growMatch (f.windows[0].role_edge[kSill], f.windows[1].role_edge[kLintel], false, z));
}

TEST (GraphMatching, DeterministicAcrossRunsAndThreads)
{
  Facade f = makeFacade (
      12, 4, [] (int) { return (WindowOptions ()); }, [] (int) { return (identity3 ()); });
  // Clutter: random short lines and small stars to the right.
  Rng rng (7);
  for (int i = 0; i < 40; ++i) {
    const Eigen::Vector3f c (static_cast<float> (rng.uniform (15.0, 25.0)),
                             static_cast<float> (rng.uniform (0.0, 12.0)), 0.0f);
    const int hub = f.builder.addNode (c);
    for (int k = 0; k < 3; ++k) {
      const double a = rng.uniform (0.0, 2.0 * kGraphPi);
      const double l = rng.uniform (0.3, 1.5);
      const Eigen::Vector3f q = c + static_cast<float> (l) * Eigen::Vector3f (std::cos (a), std::sin (a), 0.0f);
      const int n = f.builder.addNode (q);
      f.builder.addEdge (hub, n, rng.uniform () < 0.5 ? 1 : -1, rng.uniform () < 0.5 ? 1.0f : -1.0f,
                         segmentPoints (c, q, Eigen::Affine3f::Identity (), 0.02f));
    }
  }
  for (auto& e : f.builder.graph.edges)
    e.curvature = e.kind * std::abs (e.curvature);
  f.builder.finish ();

  GraphMatchingParameters p;
  p.threads = 1;
  const GraphMatchingResult full = runMatching (f.builder.graph, p);
  ASSERT_GE (full.groups.size (), 1u);
  const std::string a = serialize (full);
  const std::string b = serialize (runMatching (f.builder.graph, p));
  EXPECT_EQ (a, b);
  p.threads = 2;
  const std::string c = serialize (runMatching (f.builder.graph, p));
  EXPECT_EQ (a, c);
  // With a budget that cuts the search short.
  p.max_work = 0.5 * full.groups[0].work;
  p.threads = 1;
  const GraphMatchingResult r1 = runMatching (f.builder.graph, p);
  p.threads = 2;
  const GraphMatchingResult r2 = runMatching (f.builder.graph, p);
  EXPECT_TRUE (r1.statistics.budget_exhausted);
  EXPECT_EQ (serialize (r1), serialize (r2));
  // Without the seed skipping acceleration: every drawn seed is evaluated.
  p = GraphMatchingParameters ();
  p.skip_explained_seeds = false;
  p.max_groups = 1;
  p.threads = 1;
  const GraphMatchingResult s1 = runMatching (f.builder.graph, p);
  p.threads = 2;
  const GraphMatchingResult s2 = runMatching (f.builder.graph, p);
  EXPECT_EQ (serialize (s1), serialize (s2));
  ASSERT_EQ (s1.groups.size (), 1u);
  EXPECT_EQ (s1.groups[0].num_complete, 12);
  EXPECT_GT (s1.groups[0].seeds_evaluated, full.groups[0].seeds_evaluated);
  // Another seed still finds the 12 windows.
  p = GraphMatchingParameters ();
  p.seed = 12345;
  const GraphMatchingResult r3 = runMatching (f.builder.graph, p);
  ASSERT_GE (r3.groups.size (), 1u);
  EXPECT_EQ (r3.groups[0].num_complete, 12);
}

TEST (GraphMatching, RotatedCopiesMatch)
{
  Rng rng (3);
  std::vector<Eigen::Matrix3f> rotations;
  for (int i = 0; i < 12; ++i) {
    Eigen::Vector3f axis (static_cast<float> (rng.uniform (-1, 1)), static_cast<float> (rng.uniform (-1, 1)),
                          static_cast<float> (rng.uniform (-1, 1)));
    axis.normalize ();
    rotations.push_back (
        Eigen::AngleAxisf (static_cast<float> (rng.uniform (-kGraphPi, kGraphPi)), axis).toRotationMatrix ());
  }
  const Facade f = makeFacade (
      12, 4, [] (int) { return (WindowOptions ()); }, [&rotations] (int i) { return (rotations[i]); });
  const GraphMatchingResult r = runMatching (f.builder.graph);
  ASSERT_EQ (r.groups.size (), 1u);
  EXPECT_EQ (r.groups[0].num_complete, 12);
  EXPECT_EQ (r.groups[0].instances.size (), 11u);
  checkFacadeGroup (f, r.groups[0], false);
}

/** \brief Arc-length samples must map through F_i F_ref^-1. */
void
checkArcLength (const GraphBuilder& b, const std::vector<PatternInstance>& patterns, const GraphMatchGroup& g,
                double tol)
{
  auto patternOf = [&patterns] (int edge) {
    for (std::size_t i = 0; i < patterns.size (); ++i)
      if (std::find (patterns[i].edges.begin (), patterns[i].edges.end (), edge) != patterns[i].edges.end ())
        return (static_cast<int> (i));
    return (-1);
  };
  ArcLengthParameters ap;
  ArcLengthSamples s;
  ASSERT_TRUE (computeArcLengthSamples (b.graph, g, ap, s));
  ASSERT_EQ (s.shapes.size (), 1 + g.instances.size ());
  const int cols = static_cast<int> (g.source_nodes.size () + 16 * g.source_edges.size ());
  const int ref = patternOf (g.source_edges.front ());
  ASSERT_GE (ref, 0);
  const Eigen::Affine3d Fref = patterns[ref].transform.cast<double> ();
  for (std::size_t i = 0; i < s.shapes.size (); ++i) {
    const auto& shape = s.shapes[i];
    ASSERT_EQ (shape.cols (), cols);
    const GraphInstance& inst = s.instances[i] < 0 ? g.reference : g.instances[s.instances[i]];
    const int w = patternOf (inst.edges.front ());
    ASSERT_GE (w, 0);
    const Eigen::Affine3d M = patterns[w].transform.cast<double> () * Fref.inverse ();
    double worst = 0.0;
    for (int c = 0; c < cols; ++c)
      worst = std::max (worst, (M * Eigen::Vector3d (s.shapes[0].col (c)) - Eigen::Vector3d (shape.col (c))).norm ());
    EXPECT_LT (worst, tol) << "instance " << i;
    // Crease point correspondences: the matched point is the nearest polyline point.
    ASSERT_EQ (s.correspondences.size (), s.shapes.size ());
    EXPECT_GT (s.correspondences[i].size (), 100u);
    double worst_corr = 0.0;
    for (const auto& c : s.correspondences[i]) {
      const Eigen::Vector3d p = b.points[c.index_query].cast<double> ();
      const Eigen::Vector3d q = b.points[c.index_match].cast<double> ();
      worst_corr = std::max (worst_corr, (M * p - q).norm ());
      EXPECT_NEAR (c.distance, (p - q).norm (), 1e-3);
    }
    EXPECT_LT (worst_corr, 0.02) << "instance " << i;
  }
}

TEST (ArcLengthSamples, WindowsUnderSimilarities)
{
  GraphBuilder b;
  std::vector<PatternInstance> windows;
  for (int i = 0; i < 6; ++i) {
    const float scale = 0.8f + 0.1f * i;
    const float angle = static_cast<float> ((i - 2.5) * 0.35);
    const Eigen::Matrix3f R = Eigen::AngleAxisf (angle, Eigen::Vector3f::UnitZ ()).toRotationMatrix ();
    windows.push_back (addWindow (b, placement (scale, scale, R, Eigen::Vector3f (4.0f * i, 0.5f * i, 0.0f))));
  }
  b.finish ();
  const GraphMatchingResult r = runMatching (b.graph);
  ASSERT_EQ (r.groups.size (), 1u);
  EXPECT_EQ (r.groups[0].num_complete, 6);
  checkArcLength (b, windows, r.groups[0], 1e-4);
}

TEST (ArcLengthSamples, StraightPanelsUnderAffineMaps)
{
  GraphBuilder b;
  std::vector<PatternInstance> panels;
  for (int i = 0; i < 6; ++i) {
    Eigen::Affine3f F = Eigen::Affine3f::Identity ();
    Eigen::Matrix3f shear = Eigen::Matrix3f::Identity ();
    shear (0, 1) = 0.08f * static_cast<float> (i % 3 - 1);
    const Eigen::Matrix3f R =
        Eigen::AngleAxisf (0.2f * static_cast<float> (i), Eigen::Vector3f::UnitZ ()).toRotationMatrix ();
    F.linear () = R * shear * Eigen::Vector3f (0.8f + 0.08f * i, 1.3f - 0.07f * i, 1.0f).asDiagonal ();
    F.translation () = Eigen::Vector3f (3.0f * i, 0.0f, 0.2f * i);
    panels.push_back (addPanel (b, F));
  }
  b.finish ();
  const GraphMatchingResult r = runMatching (b.graph);
  ASSERT_GE (r.groups.size (), 1u);
  EXPECT_EQ (r.groups[0].num_complete, 6);
  EXPECT_EQ (r.groups[0].source_edges.size (), 9u);
  checkArcLength (b, panels, r.groups[0], 1e-4);

  // Partial instances: NaN columns where uncovered.
  ArcLengthParameters ap;
  ap.include_partial = true;
  ap.sample_spacing = 0.1f;
  ArcLengthSamples s;
  ASSERT_TRUE (computeArcLengthSamples (b.graph, r.groups[0], ap, s));
  EXPECT_EQ (s.shapes.size (), 6u);
  for (std::size_t c = 0; c < s.column_edge.size (); ++c)
    if (s.column_edge[c] >= 0) {
      const double l = b.graph.edges[s.column_edge[c]].length;
      const int n = std::max (2, static_cast<int> (std::lround (l / 0.1)));
      EXPECT_NEAR (s.column_parameter[c] * (n + 1), std::round (s.column_parameter[c] * (n + 1)), 1e-4);
    }
}

namespace
{

/** An arched window's outline as one chain (the straight sides are tangent to the arch,
  * so no node splits them): bottom right (r, 0) up to (r, hs), the half circle of
  * radius r over (0, hs), down to (−r, 0); the template mapped by F, with seeded jitter
  * of the crease points. */
int
addArchedOutline (GraphBuilder& b, float r, float hs, const Eigen::Affine3f& F, float step, float jitter,
                  std::uint64_t seed, float tail = 0.0f, bool backwards = false)
{
  std::vector<Eigen::Vector3f> pts = segmentPoints ({r, -tail, 0.0f}, {r, hs, 0.0f}, F, step);
  pts.push_back (F * Eigen::Vector3f (r, hs, 0.0f));
  for (const auto& p : arcPoints ({0.0f, hs, 0.0f}, r, 0.0f, static_cast<float> (kGraphPi), F, step))
    pts.push_back (p);
  pts.push_back (F * Eigen::Vector3f (-r, hs, 0.0f));
  for (const auto& p : segmentPoints ({-r, hs, 0.0f}, {-r, 0.0f, 0.0f}, F, step))
    pts.push_back (p);
  Rng rng (seed);
  for (auto& p : pts)
    p += jitter * Eigen::Vector3f (static_cast<float> (rng.uniform () - 0.5), static_cast<float> (rng.uniform () - 0.5),
                                   static_cast<float> (rng.uniform () - 0.5));
  const int a = b.addNode (F * Eigen::Vector3f (r, -tail, 0.0f));
  const int c = b.addNode (F * Eigen::Vector3f (-r, 0.0f, 0.0f));
  if (backwards) {
    std::reverse (pts.begin (), pts.end ());
    return (b.addEdge (c, a, 1, 1.0f / r, pts));
  }
  return (b.addEdge (a, c, 1, 1.0f / r, pts));
}

/** Normalised parameter of the outline point at template height y on the right side
  * (y ≤ hs) or at angle φ along the arch (arch = true). */
double
outlineParameter (double r, double hs, double y_or_phi, bool arch)
{
  const double length = 2.0 * hs + kGraphPi * r;
  return ((arch ? hs + y_or_phi * r : y_or_phi) / length);
}

} // namespace

TEST (ChainAlignment, ArchedOutlinesCorrespondByTheirTurning)
{
  // A window 1 wide with straight sides 1 high, and one 1.2 wide with sides 1.8 high,
  // rotated and moved: the spring points are at 28 % of the first outline's length and
  // at 33 % of the second's, so arc length maps the first's spring point 0.24 below the
  // second's (4.8 % of its outline). By their turning the spring points, equal heights
  // along the sides (scaled by 1.8) and equal angles along the arch correspond.
  const float r0 = 0.5f, h0 = 1.0f, r1 = 0.6f, h1 = 1.8f;
  GraphBuilder b;
  const int e0 = addArchedOutline (b, r0, h0, Eigen::Affine3f::Identity (), 0.01f, 0.004f, 1);
  const Eigen::Affine3f F (Eigen::Translation3f (5.0f, 1.0f, -2.0f) *
                           Eigen::AngleAxisf (0.7f, Eigen::Vector3f (1.0f, 2.0f, 0.5f).normalized ()));
  const int e1 = addArchedOutline (b, r1, h1, F, 0.01f, 0.004f, 2);
  b.finish ();
  const ChainParameterMap m = alignChainsByTurning (b.graph, {{e0, false}}, {{e1, false}});
  ASSERT_FALSE (m.source.empty ());
  const double len1 = 2.0 * h1 + kGraphPi * r1;
  auto check = [&] (double x, bool arch, double tol) {
    const double want = arch ? outlineParameter (r1, h1, x, true) : outlineParameter (r1, h1, x * h1 / h0, false);
    const double got = m (outlineParameter (r0, h0, x, arch));
    EXPECT_NEAR (got * len1, want * len1, tol) << (arch ? "angle " : "height ") << x;
  };
  // The sides' lower part is within the end margin (no turning there: arc length, which
  // the stretch term keeps uniform); the rest follows the turning to within a
  // hundredth of the outline (the map's resolution is 1/512 of it).
  for (const double y : {0.4, 0.6, 0.8, 1.0})
    check (y, false, 0.05);
  for (const double phi : {0.4, 0.8, 1.2, 1.6, 2.0, 2.4, 2.8})
    check (phi, true, 0.05);
  const double spring = m (outlineParameter (r0, h0, h0, false));
  EXPECT_GT (std::abs (outlineParameter (r0, h0, h0, false) - outlineParameter (r1, h1, h1, false)) * len1, 0.2)
      << "the test's arc-length error";
  EXPECT_NEAR (spring * len1, h1, 0.04);
  // Monotone, ends fixed.
  EXPECT_DOUBLE_EQ (m (0.0), 0.0);
  EXPECT_DOUBLE_EQ (m (1.0), 1.0);
  for (std::size_t k = 1; k < m.target.size (); ++k)
    EXPECT_GE (m.target[k], m.target[k - 1]);

  // The same outline onto a similar copy (uniform scale 1.5): the turning is the arc
  // length's, the map the identity to within its resolution.
  GraphBuilder c;
  const int s0 = addArchedOutline (c, r0, h0, Eigen::Affine3f::Identity (), 0.01f, 0.0f, 1);
  const int s1 = addArchedOutline (c, 1.5f * r0, 1.5f * h0, F, 0.015f, 0.0f, 2);
  c.finish ();
  const ChainParameterMap same = alignChainsByTurning (c.graph, {{s0, false}}, {{s1, false}});
  for (double x = 0.05; x < 1.0; x += 0.05)
    EXPECT_NEAR (same (x), x, 0.006) << x;
}

TEST (ChainAlignment, ClosedLoopsOfSimilarShapeKeepArcLength)
{
  // Two jittered circles (self-loops through one node), radii 0.5 and 0.8: similar
  // copies, so the map is arc length. The angle reference of a closed chain is the
  // tangent at its node (its end-to-end chord is only rounding noise).
  GraphBuilder b;
  std::vector<int> loops;
  for (const float r : {0.5f, 0.8f}) {
    const Eigen::Affine3f F (Eigen::Translation3f (3.0f * r, 0.0f, 0.0f));
    std::vector<Eigen::Vector3f> pts =
        arcPoints ({0.0f, 0.0f, 0.0f}, r, 0.0f, static_cast<float> (2.0 * kGraphPi), F, 0.01f);
    Rng rng (static_cast<std::uint64_t> (10.0f * r));
    for (auto& p : pts)
      p += 0.002f * Eigen::Vector3f (static_cast<float> (rng.uniform () - 0.5),
                                     static_cast<float> (rng.uniform () - 0.5),
                                     static_cast<float> (rng.uniform () - 0.5));
    const int n = b.addNode (F * Eigen::Vector3f (r, 0.0f, 0.0f));
    loops.push_back (b.addEdge (n, n, 1, 1.0f / r, pts));
  }
  b.finish ();
  const ChainParameterMap m = alignChainsByTurning (b.graph, {{loops[0], false}}, {{loops[1], false}});
  for (double x = 0.05; x < 1.0; x += 0.05)
    EXPECT_NEAR (m (x), x, 0.01) << x;
}

TEST (ChainAlignment, StraightAndReversedChains)
{
  GraphBuilder b;
  const Eigen::Affine3f I = Eigen::Affine3f::Identity ();
  const int n0 = b.addNode ({0.0f, 0.0f, 0.0f}), n1 = b.addNode ({1.0f, 0.0f, 0.0f});
  const int n2 = b.addNode ({0.0f, 2.0f, 0.0f}), n3 = b.addNode ({2.0f, 2.5f, 0.0f});
  const int line0 = b.addEdge (n0, n1, 1, 0.0f, segmentPoints ({0, 0, 0}, {1, 0, 0}, I, 0.01f));
  const int line1 = b.addEdge (n2, n3, 1, 0.0f, segmentPoints ({0, 2, 0}, {2, 2.5f, 0}, I, 0.01f));
  b.finish ();
  // Straight chains keep arc length.
  EXPECT_TRUE (alignChainsByTurning (b.graph, {{line0, false}}, {{line1, false}}).source.empty ());
  // A target edge stored the other way round (from its far end), walked reversed: the
  // same geometry in the same direction, the same map. The outlines are asymmetric (a
  // straight tail below one side), so walking it the wrong way would change the map.
  GraphBuilder c;
  const Eigen::Affine3f F (Eigen::Translation3f (3, 0, 0));
  const int a0 = addArchedOutline (c, 0.5f, 1.0f, I, 0.01f, 0.0f, 1, 0.3f);
  const int a1 = addArchedOutline (c, 0.6f, 1.8f, F, 0.01f, 0.0f, 2, 0.6f);
  const int a2 = addArchedOutline (c, 0.6f, 1.8f, F, 0.01f, 0.0f, 2, 0.6f, true);
  c.finish ();
  const ChainParameterMap fwd = alignChainsByTurning (c.graph, {{a0, false}}, {{a1, false}});
  const ChainParameterMap rev = alignChainsByTurning (c.graph, {{a0, false}}, {{a2, true}});
  const ChainParameterMap wrong = alignChainsByTurning (c.graph, {{a0, false}}, {{a2, false}});
  ASSERT_FALSE (fwd.source.empty ());
  ASSERT_FALSE (rev.source.empty ());
  double differs = 0.0;
  for (double x = 0.1; x < 0.95; x += 0.1) {
    EXPECT_NEAR (rev (x), fwd (x), 0.004) << x;
    differs = std::max (differs, std::abs (wrong (x) - fwd (x)));
  }
  EXPECT_GT (differs, 0.02); // the check can fail
}

TEST (GraphMatching, NodeCorrespondences)
{
  const Facade f = makeFacade (
      2, 2, [] (int) { return (WindowOptions ()); }, [] (int) { return (identity3 ()); }, false);
  GraphMatchingParameters p;
  p.min_complete_instances = 2; // two windows: a group of one copy
  const GraphMatchingResult r = runMatching (f.builder.graph, p);
  ASSERT_EQ (r.groups.size (), 1u);
  ASSERT_EQ (r.groups[0].instances.size (), 1u);
  pcl::Correspondences c;
  nodeCorrespondences (f.builder.graph, r.groups[0].instances[0], c);
  EXPECT_EQ (c.size (), 6u);
  for (const auto& x : c)
    EXPECT_NE (x.index_query, x.index_match);
}

TEST (GraphMatching, InvalidInput)
{
  GraphMatching gm;
  gm.setMinCompleteInstances (2); // the two-window facade below is one group of one copy
  GraphMatchingResult r;
  EXPECT_FALSE (gm.compute (r)); // no graph
  // Empty graph: success, nothing found.
  gm.setInputGraph (std::make_shared<const FeatureGraph> ());
  EXPECT_TRUE (gm.compute (r));
  EXPECT_TRUE (r.groups.empty ());
  // Attributes not computed.
  const Facade f = makeFacade (
      2, 2, [] (int) { return (WindowOptions ()); }, [] (int) { return (identity3 ()); }, false);
  FeatureGraph raw = f.builder.graph;
  for (auto& e : raw.edges)
    e.ends[0].node = e.ends[1].node = -1;
  gm.setInputGraph (share (raw));
  EXPECT_FALSE (gm.compute (r));
  // Bad parameter.
  gm.setInputGraph (share (f.builder.graph));
  gm.setMaxLengthRatio (0.5f);
  EXPECT_FALSE (gm.compute (r));
  EXPECT_TRUE (r.groups.empty ());
  gm.setMaxLengthRatio (3.0f);
  EXPECT_TRUE (gm.compute (r));
  EXPECT_EQ (r.groups.size (), 1u);
  // Non-finite attributes are skipped, not crashed on.
  FeatureGraph bad = f.builder.graph;
  bad.edges[0].curvature = std::numeric_limits<float>::quiet_NaN ();
  gm.setInputGraph (share (bad));
  EXPECT_TRUE (gm.compute (r));
  // Restricting to one window's edges: nothing to match.
  gm.setInputGraph (share (f.builder.graph));
  gm.setEdgeIndices (f.windows[0].edges);
  EXPECT_TRUE (gm.compute (r));
  for (const auto& g : r.groups)
    for (const auto& x : g.instances)
      for (const int e : x.edges)
        EXPECT_NE (std::find (f.windows[0].edges.begin (), f.windows[0].edges.end (), e), f.windows[0].edges.end ());
}

TEST (GraphMatching, LargeFacadeTiming)
{
  // 100 windows (700 edges) + ~1300 clutter edges; reports the time (no assertion on it).
  Facade f = makeFacade (
      100, 10, [] (int) { return (WindowOptions ()); }, [] (int) { return (identity3 ()); }, false);
  Rng rng (11);
  int clutter = 0;
  while (clutter < 1300) {
    // A random walk of 4 edges with random turns, plus a side branch.
    Eigen::Vector3f p (static_cast<float> (rng.uniform (32.0, 60.0)), static_cast<float> (rng.uniform (0.0, 40.0)),
                       0.0f);
    int prev = f.builder.addNode (p);
    double heading = rng.uniform (0.0, 2.0 * kGraphPi);
    for (int k = 0; k < 4; ++k) {
      heading += rng.uniform (-2.0, 2.0);
      const float l = static_cast<float> (rng.uniform (0.3, 2.0));
      const Eigen::Vector3f q = p + l * Eigen::Vector3f (std::cos (heading), std::sin (heading), 0.0f);
      const int n = f.builder.addNode (q);
      const int kind = rng.uniform () < 0.5 ? 1 : -1;
      f.builder.addEdge (prev, n, kind, kind * static_cast<float> (rng.uniform (0.5, 2.0)),
                         segmentPoints (p, q, Eigen::Affine3f::Identity (), 0.05f));
      if (k == 1) {
        const double hb = heading + rng.uniform (1.0, 2.0);
        const Eigen::Vector3f qb = q + 0.7f * Eigen::Vector3f (std::cos (hb), std::sin (hb), 0.0f);
        const int nb = f.builder.addNode (qb);
        f.builder.addEdge (n, nb, -kind, -kind * 1.0f, segmentPoints (q, qb, Eigen::Affine3f::Identity (), 0.05f));
        ++clutter;
      }
      prev = n;
      p = q;
      ++clutter;
    }
  }
  f.builder.finish ();
  const int edges = static_cast<int> (f.builder.graph.edges.size ());
  f.window_of.resize (edges, -1);
  f.role_of.resize (edges, -1);
  GraphMatching gm;
  gm.setInputGraph (share (f.builder.graph));
  GraphMatchingResult r;
  const auto t0 = std::chrono::steady_clock::now ();
  ASSERT_TRUE (gm.compute (r));
  const double seconds = std::chrono::duration<double> (std::chrono::steady_clock::now () - t0).count ();
  std::printf ("[ timing   ] %d edges: %.3f s, %zu groups, %lld seeds, %lld growths, "
               "work %.3g, budget %s\n",
               edges, seconds, r.groups.size (), r.statistics.seeds_evaluated, r.statistics.growths, r.statistics.work,
               r.statistics.budget_exhausted ? "exhausted" : "not exhausted");
  for (std::size_t i = 0; i < r.groups.size () && i < 6; ++i)
    std::printf ("[ timing   ]   group %zu: %zu edges, %d complete, %zu instances, %d seeds\n", i,
                 r.groups[i].source_edges.size (), r.groups[i].num_complete, r.groups[i].instances.size (),
                 r.groups[i].seeds_evaluated);
  ASSERT_GE (r.groups.size (), 1u);
  EXPECT_EQ (r.groups[0].source_edges.size (), 7u);
  EXPECT_GE (r.groups[0].num_complete, 95);
  checkFacadeGroup (f, r.groups[0]);
}

} // namespace
