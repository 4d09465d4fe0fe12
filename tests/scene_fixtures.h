/*
 * A synthetic scene for the tests by its name, its size and the options they vary, so
 * that the tests that only need "the 100k facade" say no more than that.
 */
#pragma once

#include <pcl_subsym/synth/scenes.h>

#include <cstdint>
#include <string>

namespace pcl_subsym
{
namespace test
{

/** \brief The scene called name with points points; the options not given keep their
  * SceneOptions defaults. */
inline synth::Scene
makeScene (const std::string& name, long long points, double noise = synth::SceneOptions ().noise,
           std::uint64_t seed = synth::SceneOptions ().seed,
           const std::string& sampling = synth::SceneOptions ().sampling)
{
  synth::SceneOptions o;
  o.scene = name;
  o.num_points = points;
  o.noise = noise;
  o.seed = seed;
  o.sampling = sampling;
  return synth::generateScene (o);
}

} // namespace test
} // namespace pcl_subsym
