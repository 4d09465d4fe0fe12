/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * A reader and a writer of uncompressed LAS files (ASPRS LiDAR exchange format,
 * versions 1.0 to 1.4, point data formats 0 to 10), without any LAS library.
 */
#pragma once

#include <pcl_subsym/error.h>

#include <pcl/PCLPointCloud2.h>

#include <string>
#include <vector>

namespace pcl_subsym
{

/** \brief Read a LAS file's points into a blob (one row per point record, in file order).
  *
  * Accepts LAS 1.0 to 1.4, point data formats 0 to 10 (in any of these versions),
  * uncompressed only: a `.laz` extension or a point format id with bit 6 or 7 set (what
  * LASzip writes) is refused with a hint on how to decompress. Of the variable length
  * records between the header and the point data only the Extra Bytes record (user id
  * "LASF_Spec", record id 4) is used (a coordinate system is not needed to analyse the
  * shape); the points are found through the header's offset to point data.
  *
  * Extra bytes: a record may be longer than its format's standard record. The
  * dimensions the Extra Bytes record describes sit right after the standard record, in
  * descriptor order; each scalar one (data types 1–10) becomes a field, and the others
  * (undocumented bytes, type 0, and the deprecated arrays, types 11–30) and whatever
  * bytes no descriptor covers are skipped. Without an Extra Bytes record all the bytes
  * beyond the standard record are skipped.
  *
  * The blob has height 1, width = number of points, is_dense false and these fields,
  * packed in this order (count 1 each, host byte order):
  *  - `x y z` FLOAT64: the record's int32 X·scale + offset, computed in double (not
  *    recentred: a caller working in float recentres georeferenced coordinates itself);
  *  - `intensity` UINT16, `return_number` UINT8, `number_of_returns` UINT8,
  *    `classification` UINT8 (formats 0–5: its low 5 bits, the synthetic/key-point/
  *    withheld flags dropped; formats 6–10: the whole byte), `scan_angle` FLOAT32 in
  *    degrees (formats 0–5: the int8 rank; 6–10: the int16 times 0.006°), `user_data`
  *    UINT8, `point_source_id` UINT16;
  *  - only when the format has them: `gps_time` FLOAT64 (formats 1, 3–10),
  *    `red green blue` UINT16 (2, 3, 5, 7, 8, 10), `nir` UINT16 (8, 10);
  *  - then one field per Extra Bytes dimension, named after its descriptor (characters
  *    other than letters, digits and '_' replaced by '_'; an empty name becomes
  *    `extra_<descriptor index>`; a name already taken gets the suffix `_2`, `_3`, …),
  *    of the matching type: UINT8 INT8 UINT16 INT16 UINT32 INT32 for types 1–6, FLOAT32
  *    for float, FLOAT64 for double and for the 64-bit integers (PCL fields have none;
  *    beyond 2^53 they lose precision). When the descriptor sets the scale or offset
  *    option the field is FLOAT64 raw·scale + offset. No-data values, minima and maxima
  *    are not applied.
  *
  * A file without points gives a blob with these fields and width 0.
  *
  * Everything read is checked before it is used (the file may be hostile): the
  * header's length against the version's minimum, the offset to point data, the scale
  * factors (finite, non-zero) and offsets (finite), each variable length record's length
  * against the bytes left before the point data, the Extra Bytes record (a whole number
  * of 192-byte descriptors of known types, finite non-zero scales, finite offsets, at
  * most one such record, dimensions that fit the record length) and the announced point
  * count against the bytes the file holds, before anything is allocated.
  *
  * \throws InputError(path, problem) when the file is missing, unreadable, not LAS, of
  * an unsupported version or point format, compressed, or inconsistent or truncated;
  * also when the cloud would not fit a PCLPointCloud2 (4 GiB of point data). */
pcl::PCLPointCloud2
readLas (const std::string& path);

/** \brief Write points as an uncompressed LAS 1.minor_version file of the given point
  * format (0–10); used by tests and by pcl_subsym_synth.
  *
  * Takes the fields `x y z` (required, any numeric type) and, when present, the other
  * standard fields readLas produces (`intensity return_number number_of_returns
  * classification scan_angle user_data point_source_id gps_time red green blue nir`), by
  * the same names (any numeric type): those the format has no room for are ignored,
  * those the blob lacks are written as 0.
  * Integer fields are rounded and clamped to what the record can hold (return numbers
  * 0–7 and classification 0–31 in formats 0–5, return numbers 0–15 in 6–10); scan_angle
  * is in degrees (rounded to whole degrees in formats 0–5, to 0.006° in 6–10);
  * non-finite values of these fields are written as 0.
  *
  * Coordinates: per axis, offset = the minimum coordinate rounded down to an integer,
  * and scale = 0.0001 file units, unless the coordinate range is too wide for an int32
  * at that scale (beyond about 214 km in metres); then the smallest power of ten that
  * fits. Coordinates are thus kept to within scale/2.
  *
  * Other fields are written as extra bytes: every field that is not a standard one
  * (except PCL's padding fields, named "_") or, when extra_fields is given, the fields
  * it names (none when it is empty). Each becomes one dimension of an Extra Bytes
  * variable length record (the file's only one) of the matching type (UINT8 INT8 UINT16
  * INT16 UINT32 INT32 FLOAT32 FLOAT64 → uchar char ushort short ulong long float
  * double), its bytes copied bit for bit (NaNs survive) right after the standard record,
  * in field order; a field with count n > 1 gives n dimensions name_0 … name_{n-1}. The
  * record is standard from LAS 1.4 on but is written into older versions too (PDAL and
  * LAStools read it there). readLas reads such a file back with the same fields.
  *
  * Version 1.0–1.3 files take formats 0–5 only and have the 227-byte (1.0–1.2) or
  * 235-byte (1.3) header; 1.4 files take all formats and have the 375-byte header.
  *
  * \throws OutputError(path, "cannot write …") for an unsupported format or version, a
  * blob without x y z or with non-finite coordinates, too many points for the version,
  * an extra field that is missing, standard, of another datatype, outside the point,
  * named with more than 31 characters or like another dimension, too many extra bytes
  * for a record (65535 bytes) or for the Extra Bytes record (341 dimensions), or when the
  * file cannot be written. */
void
writeLas (const std::string& path, const pcl::PCLPointCloud2& blob, int point_format = 6, int minor_version = 4,
          const std::vector<std::string>* extra_fields = nullptr);

} // namespace pcl_subsym
