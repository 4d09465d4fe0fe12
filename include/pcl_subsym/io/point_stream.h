/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * A point file read one record at a time, for files larger than memory (tiling a city
 * scan): the records are handed out as the file's own bytes, so that a subset of them
 * can be written back in the same format with every field kept.
 */
#pragma once

#include <pcl_subsym/io/input_error.h>

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <fstream>
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace pcl_subsym
{

/** \brief What a set of records holds, for the header of a file that holds them. */
struct RecordStats
{
  std::uint64_t count = 0;
  /** \brief Bounds of the finite positions (+inf / −inf while there are none). */
  Eigen::Vector3d min = Eigen::Vector3d::Constant (std::numeric_limits<double>::infinity ());
  Eigen::Vector3d max = Eigen::Vector3d::Constant (-std::numeric_limits<double>::infinity ());
  /** \brief LAS: points per return number 1..15 (index 0 = return 1). */
  std::array<std::uint64_t, 15> by_return{};
};

/** \brief PointRecordStream reads the point records of a point cloud file one at a time,
  * in file order, in memory independent of the file's size (a buffer of a few MiB).
  *
  * Formats (by extension, case-insensitive):
  *  - `.pcd` with DATA ascii or binary (binary_compressed is one compressed block that
  *    cannot be read piecewise: refused, with the command that converts it);
  *  - `.ply`, ASCII or binary (either byte order), whose first element is `vertex` with
  *    scalar properties only; the elements after the vertices (faces) are not read;
  *  - `.las` (LAS 1.0–1.4, point formats 0–10, uncompressed; the records after the
  *    header and its variable length records; extended records after the points are not
  *    read);
  *  - XYZ text (`.xyz .txt .pts .asc`): one point a line, x y z first, as loadCloud
  *    reads it (comment and blank lines skipped, a first line of column names or of one
  *    integer kept as the header).
  *
  * The header is checked as loadCloud checks it (the same parser, the same messages),
  * and its announced point count against the file's length; a body row that is not
  * numbers, has too few of them, or a body that ends early is an InputError naming the
  * line or the record, found when the stream reaches it.
  *
  * A record is the file's own bytes: a binary record of the header's point size, or a
  * text row with its line end ('\n'). header () writes the header of a file of the same
  * format holding any subset of the records, so `header (stats)` followed by the chosen
  * records, in any order, is a valid file of that format with every field kept.
  *
  * Not thread-safe; one stream per thread. */
class PointRecordStream
{
public:
  using Ptr = std::shared_ptr<PointRecordStream>;

  /** \brief Open path and read and check its header.
    * \throws InputError(path, problem) */
  explicit PointRecordStream (const std::string& path);
  ~PointRecordStream ();
  PointRecordStream (const PointRecordStream&) = delete;
  PointRecordStream&
  operator= (const PointRecordStream&) = delete;

  /** \return "pcd", "ply", "las" or "xyz". */
  const std::string&
  getFormat () const
  {
    return (format_);
  }

  /** \return the extension (with the dot, lower case) files of this format take. */
  const std::string&
  getExtension () const
  {
    return (extension_);
  }

  /** \return true for text formats (records are lines). */
  bool
  isText () const
  {
    return (text_);
  }

  /** \return the records the header announces; for XYZ text (no header count) the
    * records read so far until the end is reached, then all of them. */
  std::uint64_t
  getAnnouncedCount () const
  {
    return (announced_);
  }

  /** \brief Read the next record.
    * \param[out] xyz its position in file coordinates, in double (NaN when the file says so)
    * \param[out] record its bytes, valid until the next call
    * \return false at the end of the records
    * \throws InputError on a malformed or missing record */
  bool
  next (Eigen::Vector3d& xyz, std::string_view& record);

  /** \return the number of records read since the last rewind (the next record's row). */
  std::uint64_t
  getRow () const
  {
    return (row_);
  }

  /** \brief Start again at the first record. */
  void
  rewind ();

  /** \brief Add a record read by next () to stats (count, bounds, LAS return numbers). */
  void
  accumulate (RecordStats& stats, const Eigen::Vector3d& xyz, std::string_view record) const;

  /** \return the header of a file of this format holding stats.count records whose
    * bounds and return counts are stats (PCD: WIDTH = POINTS = count, HEIGHT 1, the
    * fields and viewpoint of the input; PLY: the input's format and vertex properties, no
    * other element; LAS: the input's header and variable length records with the count,
    * bounds and returns replaced and no extended records; XYZ: the input's header line,
    * if it has one). */
  std::string
  header (const RecordStats& stats) const;

private:
  void
  openBinaryBody ();
  bool
  nextText (Eigen::Vector3d& xyz, std::string_view& record);
  bool
  nextBinary (Eigen::Vector3d& xyz, std::string_view& record);

  std::string path_, format_, extension_;
  bool text_ = false;
  std::ifstream in_;
  std::streamoff body_ = 0;
  std::uint64_t announced_ = 0, row_ = 0, lineno_ = 0;
  std::size_t body_lines_ = 0; // header lines before the body (text messages)

  // binary records
  std::size_t record_size_ = 0;
  std::vector<char> buffer_;
  std::size_t buffer_pos_ = 0, buffer_end_ = 0;
  struct Coordinate
  {
    std::size_t offset = 0; // byte offset (binary) or value index (text)
    char type = 'F';        // 'F', 'I', 'U'
    std::size_t size = 4;
  };
  std::array<Coordinate, 3> coord_{};
  bool big_endian_ = false;
  std::size_t values_ = 0; // numbers an ASCII row must have (PCD: exactly, PLY: at least)

  // LAS
  double scale_[3] = {1, 1, 1}, offset_[3] = {0, 0, 0};
  int las_format_ = 0, las_minor_ = 0;
  std::string las_header_; // bytes before the point records

  // header pieces to write back
  std::vector<std::string> pcd_fields_; // FIELDS SIZE TYPE COUNT VIEWPOINT lines
  std::string pcd_data_;
  std::vector<std::string> ply_properties_;
  std::string ply_format_;
  std::string xyz_header_;
  bool xyz_first_ = true;

  std::string line_;
};

} // namespace pcl_subsym
