/*
 * pcl_subsym — output clouds that carry the input file's rows through (not installed):
 * the denoised cloud (every row, moved) and the completed cloud (every row, then the
 * added points), with all of the input's fields.
 */
#pragma once

#include <pcl/PCLPointCloud2.h>

#include <Eigen/Core>

#include <cstdint>
#include <string>

namespace pcl_subsym
{
class OutputFiles;

namespace tools
{

/** \brief Set field name (its first element) of row i, whatever its numeric type
  * (rounded for integers). No-op when the blob has no such field. */
void
setRowValue (pcl::PCLPointCloud2& blob, const std::string& name, std::size_t i, double value);

/** \brief Set x y z of row i (in double when the fields are double). */
void
setRowPosition (pcl::PCLPointCloud2& blob, std::size_t i, const Eigen::Vector3d& p);

/** \brief Append count zero-filled rows (the blob becomes one row high). */
void
appendRows (pcl::PCLPointCloud2& blob, std::size_t count);

/** \brief Add a field of one element (PCL datatype, e.g. pcl::PCLPointField::UINT8) at the
  * end of every row, zero-filled; no-op when the field exists. */
void
addField (pcl::PCLPointCloud2& blob, const std::string& name, std::uint8_t datatype);

/** \brief Write a blob as binary PCD or binary PLY, by the extension of path (which may
  * be a temporary name keeping the final extension). \return false when PCL's writer fails
  * \throws std::runtime_error on another extension */
bool
saveRows (const pcl::PCLPointCloud2& blob, const std::string& path);

/** \brief Write blob to final_path through out (saveRows into its temporary, checked
  * against the size the header announces); out.commit () publishes it. */
void
writeRows (OutputFiles& out, const std::string& final_path, const pcl::PCLPointCloud2& blob);

/** \brief Throws UsageError unless path ends in .pcd or .ply (case-insensitive). */
void
checkCloudOutputPath (const std::string& path);

} // namespace tools
} // namespace pcl_subsym
