#include <pcl_subsym/apps/labelled_instances.h>
#include <pcl_subsym/order_statistics.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace pcl_subsym
{

std::vector<LabelledGroup>
groupInstances (const pcl::PointCloud<PointInstanceLabel>& labels, const std::map<int, std::uint32_t>& references)
{
  std::map<int, std::map<std::uint32_t, pcl::Indices>> by_group;
  for (std::size_t i = 0; i < labels.size (); ++i) {
    const PointInstanceLabel& p = labels[i];
    if (p.label == 0 || p.group < 0)
      continue;
    if (!std::isfinite (p.x) || !std::isfinite (p.y) || !std::isfinite (p.z) || !std::isfinite (p.u) ||
        !std::isfinite (p.v) || !std::isfinite (p.w))
      continue;
    by_group[p.group][p.label].push_back (static_cast<pcl::index_t> (i));
  }
  std::vector<LabelledGroup> groups;
  for (auto& g : by_group) {
    LabelledGroup group;
    group.id = g.first;
    for (auto& inst : g.second) {
      LabelledInstance li;
      li.label = inst.first;
      li.indices = std::move (inst.second);
      group.instances.push_back (std::move (li));
    }
    const auto given = references.find (group.id);
    double best = std::numeric_limits<double>::infinity ();
    for (std::size_t k = 0; k < group.instances.size (); ++k) {
      const LabelledInstance& inst = group.instances[k];
      if (given != references.end ()) {
        if (inst.label == given->second)
          group.reference = static_cast<int> (k);
        continue;
      }
      std::vector<float> d;
      d.reserve (inst.indices.size ());
      for (const auto i : inst.indices) {
        const PointInstanceLabel& p = labels[i];
        d.push_back (std::hypot (p.x - p.u, p.y - p.v, p.z - p.w));
      }
      const double median = upperMedian (d);
      if (median < best) {
        best = median;
        group.reference = static_cast<int> (k);
      }
    }
    groups.push_back (std::move (group));
  }
  return groups;
}

} // namespace pcl_subsym
