/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Private helpers shared by the pipeline's stage files (pipeline.cpp, dense_stages.cpp);
 * not installed.
 */
#pragma once

#include <pcl_subsym/pipeline/parameters.h>
#include <pcl_subsym/subspace/subspace_model.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <sstream>
#include <stdexcept>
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

/** σ of a group's model: the floor subspace.sigma × |b0| and the estimate, the examples'
  * RMS residual outside the kept modes (which the discarded eigenvalues measure:
  * Σ_discarded λ = Σ_i |r_i|² / (k − 1)); σ is the larger ("σ corresponds to the noise
  * level in the data", few examples leave no residual to measure). */
struct ModelSigma
{
  double floor = 0.0;
  double estimate = 0.0;
  double value = 0.0;
};

/** Build a group's subspace model (Eq. 1) from k ≥ 2 example shapes with the subspace
  * parameters, and set its σ.
  * \throws std::runtime_error when the build fails (what names the model). */
inline SubspaceModel::Ptr
buildGroupModel (const SubspaceModel::ShapeList& shapes, const Parameters::Subspace& params, const std::string& what,
                 ModelSigma& sigma)
{
  auto model = std::make_shared<SubspaceModel> ();
  model->setRelativeEigenvalueThreshold (params.eigenvalue_threshold);
  model->setMaxDimension (params.max_dimension);
  if (!model->build (shapes))
    throw std::runtime_error ("building the " + what + " of a group failed");
  const Eigen::VectorXd& all = model->getAllEigenvalues ();
  double discarded = 0.0;
  for (Eigen::Index j = model->getDimension (); j < all.size (); ++j)
    discarded += std::max (all[j], 0.0);
  const double k = static_cast<double> (shapes.size ());
  sigma.floor = params.sigma * model->getMean ().norm ();
  sigma.estimate = std::sqrt (discarded * (k - 1.0) / k);
  sigma.value = std::max (sigma.floor, sigma.estimate);
  model->setSigma (sigma.value);
  return model;
}

} // namespace detail
} // namespace pcl_subsym
