/*
 * Normal orientation (features/normal_orientation.h): exact answers on a sphere and a
 * plane whose normals were given random signs.
 */
#include <pcl_subsym/features/normal_orientation.h>

#include <pcl/point_types.h>

#include <gtest/gtest.h>

#include <cmath>
#include <random>

using namespace pcl_subsym;

namespace
{
/** Points on the unit sphere (Fibonacci spiral) with outward normals. */
template <typename PointT>
pcl::PointCloud<PointT>
sphere (int n)
{
  pcl::PointCloud<PointT> c;
  const double golden = M_PI * (3.0 - std::sqrt (5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / n, r = std::sqrt (1.0 - z * z), t = golden * i;
    PointT p;
    p.x = static_cast<float> (r * std::cos (t));
    p.y = static_cast<float> (r * std::sin (t));
    p.z = static_cast<float> (z);
    p.normal_x = p.x;
    p.normal_y = p.y;
    p.normal_z = p.z;
    c.push_back (p);
  }
  return c;
}

template <typename PointT>
void
flipAtRandom (pcl::PointCloud<PointT>& c, unsigned seed)
{
  std::mt19937 rng (seed);
  for (auto& p : c)
    if (rng () & 1u)
      p.getNormalVector3fMap () *= -1.0f;
}
} // namespace

TEST (NormalOrientation, RandomSignsOnASphereAreTurnedOutward)
{
  const auto truth = sphere<pcl::PointNormal> (4000);
  EXPECT_EQ (normalSignDisagreement (truth), 0.0);
  auto c = truth;
  flipAtRandom (c, 3);
  const double before = normalSignDisagreement (c);
  EXPECT_GT (before, 0.4);
  EXPECT_LT (before, 0.6);
  orientNormalsConsistently (c, 16);
  for (std::size_t i = 0; i < c.size (); ++i)
    ASSERT_GT (c[i].getNormalVector3fMap ().dot (truth[i].getNormalVector3fMap ()), 0.999f) << i;
  EXPECT_EQ (normalSignDisagreement (c), 0.0);
}

TEST (NormalOrientation, OtherPointTypesAndAPlaneSeenFromOneSide)
{
  // A plane (an open scan of one side) with colours: one consistent sign after, the one
  // that points away from the centroid by majority (here, a plane through it: either sign
  // is consistent; all normals must agree).
  pcl::PointCloud<pcl::PointXYZRGBNormal> c;
  std::mt19937 rng (5);
  std::uniform_real_distribution<float> u (-1.0f, 1.0f);
  for (int i = 0; i < 3000; ++i) {
    pcl::PointXYZRGBNormal p;
    p.x = u (rng);
    p.y = u (rng);
    p.z = 0.0f;
    p.normal_x = p.normal_y = 0.0f;
    p.normal_z = 1.0f;
    p.r = 200;
    c.push_back (p);
  }
  flipAtRandom (c, 9);
  EXPECT_GT (normalSignDisagreement (c), 0.4);
  orientNormalsConsistently (c, 16);
  EXPECT_EQ (normalSignDisagreement (c), 0.0);
  for (const auto& p : c)
    ASSERT_EQ (std::abs (p.normal_z - c[0].normal_z), 0.0f);
  EXPECT_EQ (c[0].r, 200);
}
