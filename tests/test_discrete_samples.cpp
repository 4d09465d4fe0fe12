/*
 * The reference subgraph's symmetries and the alignment of every instance's samples to
 * them (subspace/discrete_samples.h), and the subspace model's automatic σ: exact answers
 * on a hand-made rectangle.
 */
#include <pcl_subsym/subspace/discrete_samples.h>
#include <pcl_subsym/subspace/subspace_model.h>

#include "graph_fixtures.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

using namespace pcl_subsym;
using namespace pcl_subsym::test;

namespace
{

/** A w × h rectangle of one crease kind in the xy plane, centred at the origin, as a
  * group of one (its reference, no other instance), and its arc-length samples. */
struct Rectangle
{
  GraphBuilder builder;
  GraphMatchGroup group;
  ArcLengthSamples samples;
};

void
makeRectangle (float w, float h, Rectangle& r)
{
  const Eigen::Affine3f I = Eigen::Affine3f::Identity ();
  const Eigen::Vector3f c[4] = {{-0.5f * w, -0.5f * h, 0.0f},
                                {0.5f * w, -0.5f * h, 0.0f},
                                {0.5f * w, 0.5f * h, 0.0f},
                                {-0.5f * w, 0.5f * h, 0.0f}};
  int n[4];
  for (int i = 0; i < 4; ++i)
    n[i] = r.builder.addNode (c[i]);
  for (int i = 0; i < 4; ++i)
    r.builder.addEdge (n[i], n[(i + 1) % 4], 1, 1.0f, segmentPoints (c[i], c[(i + 1) % 4], I, 0.01f));
  r.builder.finish ();
  r.group.source_edges = {0, 1, 2, 3};
  r.group.source_nodes = {0, 1, 2, 3};
  r.group.num_complete = 1;
  GraphInstance& ref = r.group.reference; // the source mapped onto itself
  for (int e = 0; e < 4; ++e) {
    GraphEdgeCorrespondence el;
    el.source = {OrientedEdge{e, false}};
    el.target = {OrientedEdge{e, false}};
    ref.elements.push_back (el);
    ref.nodes.emplace_back (e, e);
    ref.edges.push_back (e);
  }
  ref.covered_edges = 4;
  ref.coverage = 1.0;
  ref.complete = true;
  ArcLengthParameters p;
  p.align_turning = false;
  ASSERT_TRUE (computeArcLengthSamples (r.builder.graph, r.group, p, r.samples));
  ASSERT_EQ (r.samples.shapes.size (), 1u);
}

Eigen::Matrix3Xd
permuted (const Eigen::Matrix3Xd& shape, const std::vector<int>& perm)
{
  Eigen::Matrix3Xd out (3, shape.cols ());
  for (Eigen::Index c = 0; c < shape.cols (); ++c)
    out.col (c) = shape.col (perm[c]);
  return out;
}

} // namespace

TEST (ReferenceSymmetries, ARectangleHasItsFourSymmetries)
{
  // Sides 4 and 1: beyond the length ratio 3, so a long side never maps onto a short one,
  // and the symmetries are the rectangle's own: identity, the two mirrors, the half turn.
  Rectangle r;
  makeRectangle (4.0f, 1.0f, r);
  const auto perms = referenceSymmetries (r.builder.graph, r.group, r.samples, 3.0);
  ASSERT_EQ (perms.size (), 4u);
  const Eigen::Matrix3Xd& s = r.samples.shapes[0];
  for (int c = 0; c < s.cols (); ++c)
    EXPECT_EQ (perms[0][c], c); // the identity first
  // Every permutation moves the samples exactly as one of the four isometries does.
  const Eigen::Matrix3d maps[4] = {Eigen::Vector3d (1, 1, 1).asDiagonal (), Eigen::Vector3d (-1, 1, 1).asDiagonal (),
                                   Eigen::Vector3d (1, -1, 1).asDiagonal (), Eigen::Vector3d (-1, -1, 1).asDiagonal ()};
  std::vector<int> hit (4, 0);
  for (const auto& perm : perms) {
    std::vector<int> sorted (perm);
    std::sort (sorted.begin (), sorted.end ());
    for (int c = 0; c < s.cols (); ++c)
      ASSERT_EQ (sorted[c], c); // a permutation
    const Eigen::Matrix3Xd moved = permuted (s, perm);
    int which = -1;
    for (int m = 0; m < 4; ++m)
      if (((maps[m] * s) - moved).cwiseAbs ().maxCoeff () < 1e-4)
        which = m;
    ASSERT_GE (which, 0);
    ++hit[which];
  }
  EXPECT_EQ (hit, std::vector<int> ({1, 1, 1, 1}));

  // Sides 2 and 1: within the ratio, so the quarter turns and the diagonal mirrors map the
  // graph onto itself too (8, the square's group); kinds and lengths are all it checks.
  Rectangle q;
  makeRectangle (2.0f, 1.0f, q);
  EXPECT_EQ (referenceSymmetries (q.builder.graph, q.group, q.samples, 3.0).size (), 8u);
  EXPECT_EQ (referenceSymmetries (q.builder.graph, q.group, q.samples, 1.5).size (), 4u);
}

TEST (ReferenceSymmetries, AMirroredMatchIsTurnedBack)
{
  Rectangle r;
  makeRectangle (4.0f, 1.0f, r);
  const auto perms = referenceSymmetries (r.builder.graph, r.group, r.samples, 3.0);
  ASSERT_EQ (perms.size (), 4u);
  // Three more instances: the rectangle moved along x, each matched through a different
  // symmetry (as the matcher may return any of them), and slightly deformed so that the
  // fits are not exact.
  const Eigen::Matrix3Xd reference = r.samples.shapes[0];
  std::mt19937 rng (7);
  std::normal_distribution<double> noise (0.0, 1e-3);
  std::vector<Eigen::Matrix3Xd> truth;
  for (int k = 1; k < 4; ++k) {
    Eigen::Matrix3Xd shape = reference;
    shape.row (0).array () += 10.0 * k;
    for (Eigen::Index c = 0; c < shape.cols (); ++c)
      shape.col (c) += Eigen::Vector3d (noise (rng), noise (rng), 0.0);
    truth.push_back (shape);
    r.samples.shapes.push_back (permuted (shape, perms[k]));
    r.samples.instances.push_back (k - 1);
  }
  const ReferenceSymmetryAlignment a = alignToReferenceSymmetries (r.builder.graph, r.group, r.samples, 3.0);
  EXPECT_EQ (a.symmetries, 4);
  EXPECT_EQ (a.rematched, 3);
  for (int k = 1; k < 4; ++k)
    EXPECT_LT ((r.samples.shapes[k] - truth[k - 1]).cwiseAbs ().maxCoeff (), 1e-12) << k;
  // Aligned already: nothing to do.
  const ReferenceSymmetryAlignment again = alignToReferenceSymmetries (r.builder.graph, r.group, r.samples, 3.0);
  EXPECT_EQ (again.rematched, 0);
}

TEST (SubspaceModel, AutomaticSigmaIsTheResidualOutsideTheKeptModes)
{
  // Ten examples varying in two directions, a strong one that the 10 % rule keeps and a
  // weak one that it drops: the automatic σ is the RMS residual outside the kept mode
  // when that exceeds the floor (1 % of |b0|), the floor otherwise.
  const int n = 20;
  Eigen::Matrix3Xd base (3, n);
  for (int j = 0; j < n; ++j)
    base.col (j) = Eigen::Vector3d (std::cos (0.3 * j) * (1.0 + 0.1 * j), std::sin (0.3 * j), 0.05 * j);
  Eigen::Matrix3Xd strong = Eigen::Matrix3Xd::Zero (3, n), weak = Eigen::Matrix3Xd::Zero (3, n);
  for (int j = 0; j < n; ++j) {
    strong (0, j) = 0.2 * base (0, j);  // a stretch along x
    weak (2, j) = (j % 2 ? 1.0 : -1.0); // a zigzag in z
  }
  auto examples = [&] (double weak_size) {
    SubspaceModel::ShapeList shapes;
    for (int i = 0; i < 10; ++i)
      shapes.push_back (base + (i - 4.5) * strong + weak_size * ((i % 3) - 1.0) * weak);
    return shapes;
  };
  for (const double weak_size : {0.05, 0.001}) {
    SubspaceModel model;
    ASSERT_TRUE (model.build (examples (weak_size)));
    ASSERT_EQ (model.getDimension (), 1);
    // The residual of every aligned example outside the kept mode, by hand.
    const Eigen::VectorXd b0 = model.getMeanVector ();
    const Eigen::MatrixXd& B = model.getBasis ();
    double sum = 0.0;
    for (const auto& a : model.getAlignedExamples ()) {
      const Eigen::VectorXd d = Eigen::Map<const Eigen::VectorXd> (a.data (), 3 * n) - b0;
      sum += (d - B * (B.transpose () * d)).squaredNorm ();
    }
    const double rms = std::sqrt (sum / 10.0);
    EXPECT_NEAR (model.getResidualSigma (), rms, 1e-9 * (1.0 + rms));
    const double floor = 0.01 * model.getMean ().norm ();
    EXPECT_NEAR (model.getEffectiveSigma (), std::max (floor, rms), 1e-12);
    if (weak_size > 0.01)
      EXPECT_GT (rms, floor); // the noise is measured
    else
      EXPECT_LT (rms, floor); // the floor holds
    // A larger floor wins; a σ set by hand wins over both.
    model.setRelativeSigmaFloor (1.0);
    EXPECT_NEAR (model.getEffectiveSigma (), model.getMean ().norm (), 1e-12);
    // The absolute floor: the largest of the three is σ.
    model.setRelativeSigmaFloor (0.01);
    model.setSigmaFloor (0.5 * std::max (floor, rms));
    EXPECT_NEAR (model.getEffectiveSigma (), std::max (floor, rms), 1e-12);
    model.setSigmaFloor (2.0 * std::max (floor, rms));
    EXPECT_EQ (model.getEffectiveSigma (), 2.0 * std::max (floor, rms));
    model.setSigma (0.25);
    EXPECT_EQ (model.getEffectiveSigma (), 0.25);
  }
}
