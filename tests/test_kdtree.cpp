/*
 * pcl_subsym::KdTree (PCL's k-d tree instantiated without FLANN's per-query OpenMP team)
 * against pcl::KdTreeFLANN itself: the same neighbours in the same order and the same
 * distances, for k nearest, radius searches with and without a cap, sorted and unsorted,
 * over a cloud with invalid points and over a subset of indices.
 */
#include <gtest/gtest.h>

#include <pcl_subsym/search/kdtree.h>

#include <cmath>
#include <limits>
#include <random>

namespace
{

pcl::PointCloud<pcl::PointNormal>::Ptr
randomCloud (std::size_t n, unsigned seed)
{
  std::mt19937 rng (seed);
  std::uniform_real_distribution<float> u (-1.0f, 1.0f);
  pcl::PointCloud<pcl::PointNormal>::Ptr c (new pcl::PointCloud<pcl::PointNormal>);
  for (std::size_t i = 0; i < n; ++i) {
    pcl::PointNormal p;
    p.x = u (rng);
    p.y = u (rng);
    p.z = 0.2f * u (rng);
    if (i % 97 == 5) // invalid rows the tree must skip and map around
      p.x = std::numeric_limits<float>::quiet_NaN ();
    c->push_back (p);
  }
  return c;
}

template <typename A, typename B>
void
expectSameSearches (const A& theirs, const B& ours, const pcl::PointCloud<pcl::PointNormal>& queries)
{
  pcl::Indices ia, ib;
  std::vector<float> da, db;
  int compared = 0;
  for (const auto& q : queries) {
    if (!std::isfinite (q.x))
      continue;
    ASSERT_EQ (theirs.nearestKSearch (q, 7, ia, da), ours.nearestKSearch (q, 7, ib, db));
    EXPECT_EQ (ia, ib);
    EXPECT_EQ (da, db);
    for (const unsigned cap : {0u, 5u}) {
      ASSERT_EQ (theirs.radiusSearch (q, 0.08, ia, da, cap), ours.radiusSearch (q, 0.08, ib, db, cap));
      EXPECT_EQ (ia, ib);
      EXPECT_EQ (da, db);
    }
    ++compared;
  }
  EXPECT_GT (compared, 100);
}

} // namespace

TEST (KdTree, SameNeighboursAsPclKdTreeFlann)
{
  const auto cloud = randomCloud (20000, 1);
  const auto queries = randomCloud (400, 2);
  for (const bool sorted : {true, false}) {
    SCOPED_TRACE (sorted);
    pcl::KdTreeFLANN<pcl::PointNormal> theirs (sorted);
    pcl_subsym::KdTree<pcl::PointNormal> ours (sorted);
    theirs.setInputCloud (cloud);
    ours.setInputCloud (cloud);
    expectSameSearches (theirs, ours, *queries);
  }
}

TEST (KdTree, SameNeighboursOverASubsetOfIndices)
{
  const auto cloud = randomCloud (20000, 3);
  pcl::IndicesPtr subset (new pcl::Indices);
  for (int i = 0; i < 20000; i += 3)
    subset->push_back (i);
  pcl::KdTreeFLANN<pcl::PointNormal> theirs;
  pcl_subsym::KdTree<pcl::PointNormal> ours;
  theirs.setInputCloud (cloud, subset);
  ours.setInputCloud (cloud, subset);
  expectSameSearches (theirs, ours, *randomCloud (400, 4));
}

TEST (KdTree, SearchWrapperMatchesPclsForFeatures)
{
  const auto cloud = randomCloud (10000, 5);
  pcl::search::KdTree<pcl::PointNormal> theirs;
  pcl_subsym::SearchKdTree<pcl::PointNormal> ours;
  theirs.setInputCloud (cloud);
  ours.setInputCloud (cloud);
  expectSameSearches (theirs, ours, *randomCloud (300, 6));
}
