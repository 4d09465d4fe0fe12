/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Smooth pieces of the surface between its crease lines (see smooth_segments.h).
 */
#include <pcl_subsym/search/kdtree.h>
#include <pcl_subsym/dense/smooth_segments.h>
#include <pcl_subsym/order_statistics.h>

#include <pcl/kdtree/kdtree_flann.h>

#include <algorithm>
#include <cmath>
#include <deque>

namespace pcl_subsym
{

namespace
{
/** Core points a crease point looks at for the piece it joins (more than a speck holds
  * is not needed: a speck has fewer than SmoothSegmentParameters::min_piece_points). */
constexpr int kAttachCandidates = 4;
} // namespace

std::vector<int>
segmentSmoothPieces (const pcl::PointCloud<pcl::PointNormal>& cloud, const std::vector<float>& abs_kmax,
                     const SmoothSegmentParameters& params, int& num_pieces)
{
  const std::size_t n = cloud.size ();
  std::vector<int> label (n, -1);
  num_pieces = 0;
  if (n == 0 || !(params.radius > 0.0))
    return label;

  // Core points: finite position and normal, below the crease curvature.
  std::vector<char> finite (n, 0), core (n, 0);
  auto indices = std::make_shared<pcl::Indices> ();
  for (std::size_t i = 0; i < n; ++i) {
    const auto& p = cloud[i];
    finite[i] = p.getVector3fMap ().allFinite () && p.getNormalVector3fMap ().allFinite ();
    if (!finite[i])
      continue;
    const float k = i < abs_kmax.size () ? abs_kmax[i] : 0.0f;
    core[i] = std::isfinite (k) && k < params.barrier_curvature;
    if (core[i])
      indices->push_back (static_cast<int> (i));
  }
  if (indices->empty ())
    return label;

  pcl_subsym::KdTree<pcl::PointNormal> tree (false);
  tree.setInputCloud (cloud.makeShared (), indices);
  const float cos_max = static_cast<float> (std::cos (params.max_angle_deg * M_PI / 180.0));

  // Neighbour lists of the core points (in parallel; each writes its own list).
  std::vector<pcl::Indices> neighbours (indices->size ());
  std::vector<int> slot (n, -1);
  for (std::size_t s = 0; s < indices->size (); ++s)
    slot[(*indices)[s]] = static_cast<int> (s);
#pragma omp parallel for schedule(dynamic, 256)
  for (std::ptrdiff_t s = 0; s < static_cast<std::ptrdiff_t> (indices->size ()); ++s) {
    std::vector<float> d2;
    pcl::Indices found;
    const int i = (*indices)[s];
    tree.radiusSearch (cloud[i], params.radius, found, d2);
    const Eigen::Vector3f ni = cloud[i].getNormalVector3fMap ();
    auto& out = neighbours[s];
    for (const int j : found)
      if (j != i && ni.dot (cloud[j].getNormalVector3fMap ()) >= cos_max)
        out.push_back (j);
  }

  // Flood fill in index order (deterministic labels).
  std::vector<int> piece_of (n, -1);
  std::vector<int> sizes;
  std::deque<int> queue;
  for (const int seed : *indices) {
    if (piece_of[seed] >= 0)
      continue;
    const int id = static_cast<int> (sizes.size ());
    sizes.push_back (0);
    piece_of[seed] = id;
    queue.push_back (seed);
    while (!queue.empty ()) {
      const int i = queue.front ();
      queue.pop_front ();
      ++sizes[id];
      for (const int j : neighbours[slot[i]])
        if (piece_of[j] < 0) {
          piece_of[j] = id;
          queue.push_back (j);
        }
    }
  }

  // Dissolve tiny pieces, renumber the rest densely in order of first appearance.
  std::vector<int> renumber (sizes.size (), -1);
  for (const int i : *indices) {
    const int p = piece_of[i];
    if (sizes[p] < params.min_piece_points)
      continue;
    if (renumber[p] < 0)
      renumber[p] = num_pieces++;
    label[i] = renumber[p];
  }

  // Crease points (and dissolved ones) take the piece of their nearest core point, when
  // that point kept its piece (the core tree serves: a second tree over the labelled
  // points would cost as much as the flood fill's searches).
  if (num_pieces == 0 || !(params.attach_radius > 0.0))
    return label;
  const float attach2 = static_cast<float> (params.attach_radius * params.attach_radius);
  std::vector<int> attached (n, -1);
#pragma omp parallel for schedule(dynamic, 256)
  for (std::ptrdiff_t i = 0; i < static_cast<std::ptrdiff_t> (n); ++i) {
    if (!finite[i] || label[i] >= 0)
      continue;
    // The nearest of a few, for a point of a dissolved speck (its own nearest core
    // points are the speck's, without a piece).
    pcl::Indices k (kAttachCandidates);
    std::vector<float> d2 (kAttachCandidates);
    const int found = tree.nearestKSearch (cloud[i], kAttachCandidates, k, d2);
    for (int f = 0; f < found && d2[f] <= attach2; ++f)
      if (label[k[f]] >= 0) {
        attached[i] = label[k[f]];
        break;
      }
  }
  for (std::size_t i = 0; i < n; ++i)
    if (attached[i] >= 0)
      label[i] = attached[i];
  return label;
}

int
extendHost (const pcl::PointCloud<pcl::PointNormal>& cloud, const std::vector<int>& pieces,
            const std::vector<char>& crease, std::vector<char>& host, double max_offset, double max_angle_deg)
{
  const int num_pieces = static_cast<int> (host.size ());
  auto host_points = std::make_shared<pcl::Indices> ();
  for (std::size_t i = 0; i < cloud.size () && i < pieces.size (); ++i)
    if (pieces[i] >= 0 && pieces[i] < num_pieces && host[pieces[i]] && !crease[i])
      host_points->push_back (static_cast<int> (i));
  if (host_points->empty ())
    return 0;
  pcl_subsym::KdTree<pcl::PointNormal> tree (false);
  tree.setInputCloud (cloud.makeShared (), host_points);
  // Per non-host piece: the signed offsets of its core points from the tangent plane of
  // the nearest host point, and how many of their normals agree with that point's.
  std::vector<std::vector<float>> offsets (num_pieces);
  std::vector<int> agree (num_pieces, 0);
  const float cos_max = static_cast<float> (std::cos (max_angle_deg * M_PI / 180.0));
  pcl::Indices k (1);
  std::vector<float> d2 (1);
  for (std::size_t i = 0; i < cloud.size () && i < pieces.size (); ++i) {
    const int p = pieces[i];
    if (p < 0 || p >= num_pieces || host[p] || crease[i])
      continue;
    if (tree.nearestKSearch (cloud[i], 1, k, d2) != 1)
      continue;
    const auto& h = cloud[k[0]];
    const Eigen::Vector3f n = h.getNormalVector3fMap ();
    offsets[p].push_back (n.dot (cloud[i].getVector3fMap () - h.getVector3fMap ()));
    agree[p] += n.dot (cloud[i].getNormalVector3fMap ()) >= cos_max;
  }
  int added = 0;
  for (int p = 0; p < num_pieces; ++p) {
    auto& o = offsets[p];
    if (o.empty () || 2 * agree[p] < static_cast<int> (o.size ()))
      continue;
    if (std::abs (upperMedian (o)) <= max_offset) {
      host[p] = 1;
      ++added;
    }
  }
  return added;
}

std::vector<int>
linkPiecesIntoObjects (const pcl::PointCloud<pcl::PointNormal>& cloud, const std::vector<int>& pieces,
                       const std::vector<char>& crease, const std::vector<char>& host, double link_radius,
                       double host_radius)
{
  const int num_pieces = static_cast<int> (host.size ());
  std::vector<int> parent (num_pieces);
  for (int p = 0; p < num_pieces; ++p)
    parent[p] = p;
  auto find = [&parent] (int p) {
    while (parent[p] != p)
      p = parent[p] = parent[parent[p]];
    return p;
  };
  // The points of pieces that are not crease points: what a crease point sees.
  auto core = std::make_shared<pcl::Indices> ();
  for (std::size_t i = 0; i < cloud.size (); ++i)
    if (i < pieces.size () && pieces[i] >= 0 && pieces[i] < num_pieces && !crease[i])
      core->push_back (static_cast<int> (i));
  std::vector<int> object (num_pieces, -1);
  if (!core->empty () && link_radius > 0.0) {
    pcl_subsym::KdTree<pcl::PointNormal> tree (false);
    tree.setInputCloud (cloud.makeShared (), core);
    // Per crease point: the non-host pieces it sees, and whether it sees the host.
    std::vector<std::vector<int>> seen (cloud.size ());
    std::vector<char> sees_host (cloud.size (), 0);
    const float host2 = static_cast<float> (host_radius * host_radius);
    const float link2 = static_cast<float> (link_radius * link_radius);
#pragma omp parallel for schedule(dynamic, 256)
    for (std::ptrdiff_t i = 0; i < static_cast<std::ptrdiff_t> (cloud.size ()); ++i) {
      if (!crease[i] || !cloud[i].getVector3fMap ().allFinite ())
        continue;
      pcl::Indices found;
      std::vector<float> d2;
      tree.radiusSearch (cloud[i], std::max (link_radius, host_radius), found, d2);
      auto& l = seen[i];
      for (std::size_t f = 0; f < found.size (); ++f) {
        const int p = pieces[found[f]];
        if (host[p])
          sees_host[i] = sees_host[i] || d2[f] <= host2;
        else if (d2[f] <= link2)
          l.push_back (p);
      }
      std::sort (l.begin (), l.end ());
      l.erase (std::unique (l.begin (), l.end ()), l.end ());
    }
    // Pieces that one crease point borders at once, without seeing the host, are one
    // object.
    for (std::size_t i = 0; i < seen.size (); ++i) {
      const auto& l = seen[i];
      if (sees_host[i])
        continue;
      for (std::size_t a = 1; a < l.size (); ++a) {
        const int ra = find (l[0]), rb = find (l[a]);
        if (ra != rb)
          parent[std::max (ra, rb)] = std::min (ra, rb);
      }
    }
  }
  for (int p = 0; p < num_pieces; ++p)
    if (!host[p])
      object[p] = find (p);
  return object;
}

std::vector<int>
piecesTakenBy (const std::vector<int>& region, const std::vector<int>& pieces, const std::vector<int>& piece_sizes,
               double min_fraction)
{
  std::map<int, int> count;
  for (const int i : region)
    if (i >= 0 && static_cast<std::size_t> (i) < pieces.size () && pieces[i] >= 0)
      ++count[pieces[i]];
  std::vector<int> taken;
  for (const auto& [piece, c] : count)
    if (piece < static_cast<int> (piece_sizes.size ()) && c >= min_fraction * piece_sizes[piece])
      taken.push_back (piece);
  return taken;
}

} // namespace pcl_subsym
