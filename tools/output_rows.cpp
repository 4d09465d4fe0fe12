#include "output_rows.h"
#include "tool_common.h"

#include <pcl_subsym/io/output_files.h>

#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace pcl_subsym
{
namespace tools
{

namespace
{

std::string
lowerExtension (const std::string& path)
{
  const auto dot = path.find_last_of ('.');
  std::string ext = dot == std::string::npos ? std::string () : path.substr (dot);
  std::transform (ext.begin (), ext.end (), ext.begin (), [] (unsigned char c) { return std::tolower (c); });
  return ext;
}

const pcl::PCLPointField*
field (const pcl::PCLPointCloud2& blob, const std::string& name)
{
  for (const auto& f : blob.fields)
    if (f.name == name)
      return &f;
  return nullptr;
}

template <typename T>
void
store (std::uint8_t* at, double value)
{
  T v;
  if constexpr (std::is_floating_point_v<T>)
    v = static_cast<T> (value);
  else
    v = std::isfinite (value) ? static_cast<T> (std::llround (value)) : T (0);
  std::memcpy (at, &v, sizeof (T));
}

std::size_t
sizeOf (std::uint8_t datatype)
{
  switch (datatype) {
  case pcl::PCLPointField::INT8:
  case pcl::PCLPointField::UINT8:
    return 1;
  case pcl::PCLPointField::INT16:
  case pcl::PCLPointField::UINT16:
    return 2;
  case pcl::PCLPointField::INT32:
  case pcl::PCLPointField::UINT32:
  case pcl::PCLPointField::FLOAT32:
    return 4;
  case pcl::PCLPointField::FLOAT64:
    return 8;
  default:
    return 0;
  }
}

} // namespace

void
setRowValue (pcl::PCLPointCloud2& blob, const std::string& name, std::size_t i, double value)
{
  const pcl::PCLPointField* f = field (blob, name);
  if (!f)
    return;
  std::uint8_t* at = blob.data.data () + i * blob.point_step + f->offset;
  switch (f->datatype) {
  case pcl::PCLPointField::INT8:
    store<std::int8_t> (at, value);
    break;
  case pcl::PCLPointField::UINT8:
    store<std::uint8_t> (at, value);
    break;
  case pcl::PCLPointField::INT16:
    store<std::int16_t> (at, value);
    break;
  case pcl::PCLPointField::UINT16:
    store<std::uint16_t> (at, value);
    break;
  case pcl::PCLPointField::INT32:
    store<std::int32_t> (at, value);
    break;
  case pcl::PCLPointField::UINT32:
    store<std::uint32_t> (at, value);
    break;
  case pcl::PCLPointField::FLOAT32:
    store<float> (at, value);
    break;
  case pcl::PCLPointField::FLOAT64:
    store<double> (at, value);
    break;
  default:
    break;
  }
}

void
setRowPosition (pcl::PCLPointCloud2& blob, std::size_t i, const Eigen::Vector3d& p)
{
  setRowValue (blob, "x", i, p.x ());
  setRowValue (blob, "y", i, p.y ());
  setRowValue (blob, "z", i, p.z ());
}

void
appendRows (pcl::PCLPointCloud2& blob, std::size_t count)
{
  const std::size_t rows = static_cast<std::size_t> (blob.width) * blob.height;
  // Rows may be padded (row_step > width × point_step); repack them densely first.
  if (blob.height > 1 && blob.row_step != blob.width * blob.point_step) {
    std::vector<std::uint8_t> packed (rows * blob.point_step);
    for (std::uint32_t r = 0; r < blob.height; ++r)
      std::memcpy (packed.data () + r * blob.width * blob.point_step, blob.data.data () + r * blob.row_step,
                   static_cast<std::size_t> (blob.width) * blob.point_step);
    blob.data.swap (packed);
  }
  blob.data.resize ((rows + count) * blob.point_step, 0);
  blob.width = static_cast<std::uint32_t> (rows + count);
  blob.height = 1;
  blob.row_step = blob.width * blob.point_step;
  blob.is_dense = false;
}

void
addField (pcl::PCLPointCloud2& blob, const std::string& name, std::uint8_t datatype)
{
  if (field (blob, name))
    return;
  const std::size_t size = sizeOf (datatype);
  if (size == 0)
    throw std::invalid_argument ("addField: unknown datatype");
  const std::size_t rows = static_cast<std::size_t> (blob.width) * blob.height;
  const std::size_t old_step = blob.point_step;
  const std::size_t new_step = old_step + size;
  std::vector<std::uint8_t> data (rows * new_step, 0);
  for (std::size_t r = 0; r < blob.height; ++r)
    for (std::size_t c = 0; c < blob.width; ++c)
      std::memcpy (data.data () + (r * blob.width + c) * new_step, blob.data.data () + r * blob.row_step + c * old_step,
                   old_step);
  pcl::PCLPointField f;
  f.name = name;
  f.offset = static_cast<std::uint32_t> (old_step);
  f.datatype = datatype;
  f.count = 1;
  blob.fields.push_back (f);
  blob.point_step = static_cast<std::uint32_t> (new_step);
  blob.row_step = static_cast<std::uint32_t> (new_step * blob.width);
  blob.data.swap (data);
}

bool
saveRows (const pcl::PCLPointCloud2& blob, const std::string& path)
{
  const std::string ext = lowerExtension (path);
  int rc = -1;
  if (ext == ".pcd")
    rc = pcl::io::savePCDFile (path, blob, Eigen::Vector4f::Zero (), Eigen::Quaternionf::Identity (), true);
  else if (ext == ".ply")
    rc = pcl::io::savePLYFile (path, blob, Eigen::Vector4f::Zero (), Eigen::Quaternionf::Identity (), true, false);
  else
    throw std::runtime_error ("cannot write " + path + ": unknown extension");
  return rc >= 0;
}

void
writeRows (OutputFiles& out, const std::string& final_path, const pcl::PCLPointCloud2& blob)
{
  out.write (
      final_path,
      [&blob] (const std::string& tmp) {
        if (!saveRows (blob, tmp))
          throw std::runtime_error ("cannot write " + tmp);
        return true;
      },
      blob.data.size () + 65536);
}

void
checkCloudOutputPath (const std::string& path)
{
  if (path.empty ())
    throw UsageError ("'': not a valid output file (an empty name after -o)");
  const std::string ext = lowerExtension (path);
  if (ext != ".pcd" && ext != ".ply")
    throw UsageError (path + ": the output must be a .pcd or .ply file");
}

} // namespace tools
} // namespace pcl_subsym
