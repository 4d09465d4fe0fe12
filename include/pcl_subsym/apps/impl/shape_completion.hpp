/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Implementation of ShapeCompletion (see shape_completion.h).
 */
#pragma once

#include <pcl_subsym/apps/labelled_instances.h>
#include <pcl_subsym/search/kdtree.h>
#include <pcl_subsym/apps/shape_completion.h>
#include <pcl_subsym/subspace/subspace_model.h>

#include <pcl/console/print.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/type_traits.h>

#include <Eigen/LU>

#include <cmath>
#include <vector>

namespace pcl_subsym
{

template <typename PointT>
ShapeCompletion<PointT>::ShapeCompletion ()
  : Base ("ShapeCompletion"), hole_distance_ (0.0), min_missing_ (0.05), max_base_ (20000)
{}

template <typename PointT>
void
ShapeCompletion<PointT>::performProcessing (PointCloud& output)
{
  stats_ = CompletionStatistics ();
  added_labels_.clear ();
  const char* cls = this->getClassName ().c_str ();
  if (!this->labelsMatchInput ()) {
    output.clear ();
    return;
  }
  if (!(hole_distance_ > 0.0) || !(min_missing_ >= 0.0 && min_missing_ <= 1.0)) {
    PCL_ERROR ("[pcl_subsym::%s::process] Invalid hole distance %g or minimum missing fraction %g.\n", cls,
               hole_distance_, min_missing_);
    output.clear ();
    return;
  }
  output = *input_;
  const auto& labels = *labels_;
  auto xyz = pcl::make_shared<pcl::PointCloud<pcl::PointXYZ>> ();
  xyz->reserve (input_->size ());
  for (const auto& p : *input_)
    if (std::isfinite (p.x) && std::isfinite (p.y) && std::isfinite (p.z))
      xyz->push_back (pcl::PointXYZ (p.x, p.y, p.z));
  if (xyz->empty ())
    return;
  pcl_subsym::KdTree<pcl::PointXYZ> tree;
  tree.setInputCloud (xyz);
  const float r2 = static_cast<float> (hole_distance_ * hole_distance_);
  auto covered = [&] (const Eigen::Vector3f& p) {
    pcl::PointXYZ q;
    q.getVector3fMap () = p;
    pcl::Indices nn (1);
    std::vector<float> d2 (1);
    return p.allFinite () && tree.nearestKSearch (q, 1, nn, d2) > 0 && d2[0] <= r2;
  };
  InstanceMapOptions map_options = map_options_;
  map_options.threads = static_cast<int> (threads_);

  for (const LabelledGroup& group : groupInstances (labels, references_)) {
    if (group.instances.size () < 2 || group.reference < 0)
      continue;
    // Step 1: the base geometry and every instance's shape in correspondence with it.
    const LabelledInstance& ref = group.instances[static_cast<std::size_t> (group.reference)];
    const std::size_t n_ref = ref.indices.size ();
    const std::size_t n = std::min (n_ref, std::max<std::size_t> (16, max_base_));
    Eigen::Matrix3Xf base (3, static_cast<Eigen::Index> (n));
    std::vector<Eigen::Vector3f> base_normal (n, Eigen::Vector3f::Zero ());
    for (std::size_t k = 0; k < n; ++k) {
      const std::size_t i = static_cast<std::size_t> (ref.indices[(k * n_ref) / n]);
      base.col (static_cast<Eigen::Index> (k)) = Eigen::Vector3f (labels[i].u, labels[i].v, labels[i].w);
      if constexpr (pcl::traits::has_normal_v<PointT>)
        base_normal[k] = (*input_)[i].getNormalVector3fMap ();
    }
    struct Fitted
    {
      const LabelledInstance* instance;
      Eigen::Matrix3Xf shape;
      std::vector<Eigen::Matrix3f> jacobian;
      std::vector<bool> present;
      double missing = 0.0;
    };
    std::vector<Fitted> fitted;
    for (const LabelledInstance& inst : group.instances) {
      const Eigen::Index m = static_cast<Eigen::Index> (inst.indices.size ());
      Eigen::Matrix3Xf from (3, m), to (3, m);
      for (Eigen::Index j = 0; j < m; ++j) {
        const std::size_t i = static_cast<std::size_t> (inst.indices[j]);
        from.col (j) = Eigen::Vector3f (labels[i].u, labels[i].v, labels[i].w);
        to.col (j) = (*input_)[i].getVector3fMap ();
      }
      Fitted f;
      f.instance = &inst;
      if (!fitInstanceMap (from, to, base, map_options, f.shape, &f.jacobian))
        continue;
      // Step 2: which base points the instance has.
      f.present.resize (n);
      std::size_t missing = 0;
      for (std::size_t k = 0; k < n; ++k) {
        f.present[k] = covered (f.shape.col (static_cast<Eigen::Index> (k)));
        missing += !f.present[k];
      }
      f.missing = static_cast<double> (missing) / static_cast<double> (n);
      fitted.push_back (std::move (f));
    }
    SubspaceModel model;
    SubspaceModel::ShapeList examples;
    for (const Fitted& f : fitted)
      if (f.missing < min_missing_)
        examples.push_back (f.shape.template cast<double> ());
    const bool has_model = examples.size () >= 2 && model.build (examples);
    stats_.groups += has_model;

    // Steps 3–4: every partial instance projected, its missing points added.
    for (const Fitted& f : fitted) {
      ++stats_.instances;
      if (f.missing < min_missing_)
        continue;
      Eigen::Matrix3Xf shape = f.shape;
      CompletionStatistics::Instance info;
      info.label = f.instance->label;
      info.missing_fraction = f.missing;
      if (has_model) {
        SubspaceModel::Shape observed = f.shape.template cast<double> ();
        for (std::size_t k = 0; k < n; ++k)
          if (!f.present[k])
            observed.col (static_cast<Eigen::Index> (k)).setConstant (std::numeric_limits<double>::quiet_NaN ());
        const SubspaceModel::Projection p = model.projectPartial (observed);
        info.fit_rms = p.residual;
        info.mahalanobis = p.mahalanobis;
        if (!(p.residual <= hole_distance_)) {
          ++stats_.failed;
          stats_.per_instance.push_back (info);
          continue;
        }
        shape = model.reconstruct (p.coefficients, p.transformation).template cast<float> ();
      }
      for (std::size_t k = 0; k < n; ++k) {
        const Eigen::Vector3f x = shape.col (static_cast<Eigen::Index> (k));
        if (f.present[k] || !x.allFinite () || covered (x))
          continue;
        PointT q = PointT ();
        q.x = x.x ();
        q.y = x.y ();
        q.z = x.z ();
        if constexpr (pcl::traits::has_normal_v<PointT>) {
          // Normals transform by the inverse transpose of the map's Jacobian.
          Eigen::Matrix3f Jinv;
          bool invertible = false;
          f.jacobian[k].computeInverseWithCheck (Jinv, invertible, 1e-6f);
          Eigen::Vector3f nrm = invertible ? Eigen::Vector3f (Jinv.transpose () * base_normal[k]) : base_normal[k];
          if (nrm.norm () > 0.f)
            nrm.normalize ();
          q.normal_x = nrm.x ();
          q.normal_y = nrm.y ();
          q.normal_z = nrm.z ();
        }
        output.push_back (q);
        added_labels_.push_back (f.instance->label);
        ++info.added;
      }
      stats_.points_added += info.added;
      stats_.completed += info.added > 0;
      stats_.per_instance.push_back (info);
    }
  }
  output.width = static_cast<std::uint32_t> (output.size ());
  output.height = 1;
}

} // namespace pcl_subsym

#define PCL_SUBSYM_INSTANTIATE_ShapeCompletion(T) template class pcl_subsym::ShapeCompletion<T>;
