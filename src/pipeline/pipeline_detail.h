/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Private helpers shared by the pipeline's stage files (pipeline.cpp, dense_stages.cpp);
 * not installed.
 */
#pragma once

#include <pcl_subsym/error.h>
#include <pcl_subsym/pipeline/parameters.h>
#include <pcl_subsym/pipeline/pipeline.h>
#include <pcl_subsym/subspace/subspace_model.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <sstream>
#include <string>

namespace pcl_subsym
{
namespace detail
{

/** "0.123 s", for the progress messages. */
inline std::string
seconds (double s)
{
  std::ostringstream o;
  o << s << " s";
  return o.str ();
}

/** The outline of an instance: its arc-length samples, with the columns a partial match
  * misses taken from the fitted model shape T (b0 + B β). */
inline Eigen::Matrix3Xd
instanceOutline (const DiscreteGroupModel& g, const DiscreteInstance& inst)
{
  Eigen::Matrix3Xd outline = inst.samples;
  if (outline.allFinite () || !g.model || g.model->empty ())
    return outline;
  const Eigen::Matrix3Xd fitted = g.model->reconstruct (inst.coefficients, inst.transform);
  if (fitted.cols () != outline.cols ())
    return outline;
  for (Eigen::Index c = 0; c < outline.cols (); ++c)
    if (!outline.col (c).allFinite ())
      outline.col (c) = fitted.col (c);
  return outline;
}

/** σ of a group's model (SubspaceModel's automatic σ): the floor subspace.sigma × |b0|,
  * the estimate (the examples' residual outside the kept modes), and the value in use,
  * the larger of the two. */
struct ModelSigma
{
  double floor = 0.0;
  double estimate = 0.0;
  double value = 0.0;
};

/** Build a group's subspace model (Eq. 1) from k ≥ 2 example shapes with the subspace
  * parameters; its σ is automatic (SubspaceModel::getEffectiveSigma), at least
  * sigma_floor. \throws StageError when the build fails (what names the model). */
inline SubspaceModel::Ptr
buildGroupModel (const SubspaceModel::ShapeList& shapes, const Parameters::Subspace& params, const std::string& what,
                 ModelSigma& sigma, double sigma_floor = 0.0)
{
  auto model = std::make_shared<SubspaceModel> ();
  model->setRelativeEigenvalueThreshold (params.eigenvalue_threshold);
  model->setMaxDimension (params.max_dimension);
  model->setRelativeSigmaFloor (params.sigma);
  model->setSigmaFloor (sigma_floor);
  if (!model->build (shapes))
    throw StageError ("building the " + what + " of a group failed");
  sigma.floor = std::max (params.sigma * model->getMean ().norm (), sigma_floor);
  sigma.estimate = model->getResidualSigma ();
  sigma.value = model->getEffectiveSigma ();
  return model;
}

} // namespace detail
} // namespace pcl_subsym
