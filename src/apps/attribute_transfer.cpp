#include <pcl_subsym/apps/attribute_transfer.h>
#include <pcl_subsym/apps/labelled_instances.h>

#include <pcl/console/print.h>

#include <flann/flann.hpp>

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace pcl_subsym
{

namespace
{

/** The value of one target from its first count neighbours (rows of source_values,
  * squared distances ascending): the nearest's at count 1, else the inverse-distance
  * weighted mean (average) or the row with the largest summed weight (vote). Neighbours
  * at distance 0 take all the weight when there are any. */
Eigen::RowVectorXf
combineNeighbours (const Eigen::MatrixXf& source_values, const int* nn, const float* d2, std::size_t count,
                   bool average)
{
  if (count == 1)
    return source_values.row (nn[0]);
  std::vector<double> weight (count);
  const bool coincident = d2[0] <= 0.0f;
  for (std::size_t i = 0; i < count; ++i)
    weight[i] = coincident ? (d2[i] <= 0.0f ? 1.0 : 0.0) : 1.0 / std::sqrt (static_cast<double> (d2[i]));
  if (average) {
    Eigen::RowVectorXd sum = Eigen::RowVectorXd::Zero (source_values.cols ());
    double total = 0.0;
    for (std::size_t i = 0; i < count; ++i) {
      sum += weight[i] * source_values.row (nn[i]).cast<double> ();
      total += weight[i];
    }
    return (sum / total).cast<float> ();
  }
  // Weighted vote over the distinct rows; strict > keeps the nearer row on a tie.
  std::size_t best = 0;
  double best_weight = -1.0;
  for (std::size_t i = 0; i < count; ++i) {
    bool seen = false;
    for (std::size_t j = 0; j < i && !seen; ++j)
      seen = source_values.row (nn[j]) == source_values.row (nn[i]);
    if (seen)
      continue;
    double w = 0.0;
    for (std::size_t j = i; j < count; ++j)
      if (source_values.row (nn[j]) == source_values.row (nn[i]))
        w += weight[j];
    if (w > best_weight) {
      best_weight = w;
      best = i;
    }
  }
  return source_values.row (nn[best]);
}

} // namespace

AttributeTransfer::AttributeTransfer ()
  : source_label_ (0), neighbours_ (1), max_distance_ (0.0), average_ (true), threads_ (0), name_ ("AttributeTransfer")
{}

bool
AttributeTransfer::initCompute (const Eigen::MatrixXf& values) const
{
  if (!labels_ || labels_->empty ()) {
    PCL_ERROR ("[pcl_subsym::%s::transfer] No labels were given (setLabels).\n", getClassName ().c_str ());
    return false;
  }
  if (static_cast<std::size_t> (values.rows ()) != labels_->size () || values.cols () < 1) {
    PCL_ERROR ("[pcl_subsym::%s::transfer] The values are %ld x %ld; they need one row per labels row (%zu) and at "
               "least one column.\n",
               getClassName ().c_str (), static_cast<long> (values.rows ()), static_cast<long> (values.cols ()),
               labels_->size ());
    return false;
  }
  if (neighbours_ < 1) {
    PCL_ERROR ("[pcl_subsym::%s::transfer] The number of neighbours (%d) must be at least 1.\n",
               getClassName ().c_str (), neighbours_);
    return false;
  }
  if (!(max_distance_ >= 0.0) || !std::isfinite (max_distance_)) {
    PCL_ERROR ("[pcl_subsym::%s::transfer] The maximum distance (%g) must be finite and >= 0.\n",
               getClassName ().c_str (), max_distance_);
    return false;
  }
  if (threads_ < 0) {
    PCL_ERROR ("[pcl_subsym::%s::transfer] The number of threads (%d) must be >= 0.\n", getClassName ().c_str (),
               threads_);
    return false;
  }
  if (source_label_ == 0) {
    PCL_ERROR ("[pcl_subsym::%s::transfer] No source label was given (label 0 is no instance).\n",
               getClassName ().c_str ());
    return false;
  }
  return true;
}

bool
AttributeTransfer::transfer (const Eigen::MatrixXf& values, Eigen::MatrixXf& output)
{
  result_ = AttributeTransferResult ();
  const auto fail = [&output] {
    output.resize (0, 0);
    return false;
  };
  if (!initCompute (values))
    return fail ();
  const LabelCloud& labels = *labels_;

  // The source's group and the source among its instances.
  const std::vector<LabelledGroup> groups = groupInstances (labels);
  const LabelledGroup* group = nullptr;
  std::size_t source = 0;
  for (const auto& g : groups)
    for (std::size_t k = 0; k < g.instances.size (); ++k)
      if (g.instances[k].label == source_label_) {
        group = &g;
        source = k;
      }
  if (!group) {
    bool present = false, grouped = false;
    for (const auto& p : labels)
      if (p.label == source_label_) {
        present = true;
        grouped = grouped || p.group >= 0;
      }
    PCL_ERROR ("[pcl_subsym::%s::transfer] Source label %u %s.\n", getClassName ().c_str (), source_label_,
               !present   ? "is not in the labels"
               : !grouped ? "belongs to no group"
                          : "has no point with a finite position and u v w");
    return fail ();
  }

  // The lookup: the source points' u v w, those whose values are finite.
  const pcl::Indices& source_rows = group->instances[source].indices;
  std::vector<float> source_uvw;
  source_uvw.reserve (3 * source_rows.size ());
  std::vector<pcl::index_t> kept;
  kept.reserve (source_rows.size ());
  for (const auto i : source_rows)
    if (values.row (i).allFinite ()) {
      const PointInstanceLabel& p = labels[i];
      source_uvw.insert (source_uvw.end (), {p.u, p.v, p.w});
      kept.push_back (i);
    }
  if (kept.empty ()) {
    PCL_ERROR ("[pcl_subsym::%s::transfer] No point of source label %u has finite values.\n", getClassName ().c_str (),
               source_label_);
    return fail ();
  }
  Eigen::MatrixXf source_values (kept.size (), values.cols ());
  for (std::size_t j = 0; j < kept.size (); ++j)
    source_values.row (j) = values.row (kept[j]);
  // FLANN's single-index k-d tree, the index pcl::KdTreeFLANN builds, queried in batches:
  // KdTreeFLANN::nearestKSearch opens an OpenMP region per query (about 2 µs each, and
  // slower inside a parallel loop of ours); a batch shares one (5x faster on 265k
  // keyboard targets).
  flann::Index<flann::L2_Simple<float>> tree (flann::Matrix<float> (source_uvw.data (), kept.size (), 3),
                                              flann::KDTreeSingleIndexParams (15));
  tree.buildIndex ();

  std::vector<pcl::index_t> targets;
  for (std::size_t g = 0; g < group->instances.size (); ++g)
    if (g != source)
      targets.insert (targets.end (), group->instances[g].indices.begin (), group->instances[g].indices.end ());

  const std::size_t k = std::min<std::size_t> (static_cast<std::size_t> (neighbours_), kept.size ());
  const float max_d2 = max_distance_ > 0.0 ? static_cast<float> (max_distance_ * max_distance_)
                                           : std::numeric_limits<float>::infinity ();
  const bool average = average_;
  const int threads = threads_ > 0 ? threads_ : omp_get_max_threads ();
  flann::SearchParams search (flann::FLANN_CHECKS_UNLIMITED, 0.0f, true); // exact, nearest first
  search.cores = threads;
  Eigen::MatrixXf target_values (targets.size (), values.cols ());
  std::vector<char> changed (targets.size (), 0);
  constexpr std::size_t kBatch = 16384;
  std::vector<float> queries (3 * kBatch), d2 (kBatch * k);
  std::vector<int> nn (kBatch * k);
  for (std::size_t first = 0; first < targets.size (); first += kBatch) {
    const std::size_t count = std::min (kBatch, targets.size () - first);
    for (std::size_t t = 0; t < count; ++t) {
      const PointInstanceLabel& p = labels[targets[first + t]];
      queries[3 * t] = p.u;
      queries[3 * t + 1] = p.v;
      queries[3 * t + 2] = p.w;
    }
    flann::Matrix<int> nn_m (nn.data (), count, k);
    flann::Matrix<float> d2_m (d2.data (), count, k);
    tree.knnSearch (flann::Matrix<float> (queries.data (), count, 3), nn_m, d2_m, k, search);
    const long batch = static_cast<long> (count);
#pragma omp parallel for default(none) shared(nn, d2, source_values, target_values, changed, k, max_d2, average,       \
                                              first, batch) num_threads(threads) schedule(static)
    for (long t = 0; t < batch; ++t) {
      const int* ni = nn.data () + t * k;
      const float* di = d2.data () + t * k;
      std::size_t within = 0;
      while (within < k && ni[within] >= 0 && di[within] <= max_d2)
        ++within;
      if (within == 0)
        continue;
      target_values.row (first + t) = combineNeighbours (source_values, ni, di, within, average);
      changed[first + t] = 1;
    }
  }

  output = values;
  for (std::size_t t = 0; t < targets.size (); ++t)
    if (changed[t]) {
      output.row (targets[t]) = target_values.row (t);
      ++result_.changed;
    }
  result_.group = group->id;
  result_.source_points = kept.size ();
  result_.target_instances = group->instances.size () - 1;
  result_.target_points = targets.size ();
  result_.beyond_max_distance = targets.size () - result_.changed;
  return true;
}

} // namespace pcl_subsym
