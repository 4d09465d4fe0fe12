/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The configuration files, the reports and the ground truth of the synthetic scenes are
 * nlohmann::ordered_json values (objects keep their insertion order). These helpers read
 * them as strictly as our files need and write them in the layout our files have:
 *
 *  - parse / parseFile: RFC 8259 (nlohmann's parser), and besides it no duplicate keys,
 *    no byte order mark, at most 256 levels of nesting and no number beyond a double;
 *    every error says where ("line 3, column 14: …").
 *  - at / find / array and the typed reads asBool, asNumber, asInt, asUnsigned, asString:
 *    a missing key, an index out of range, a wrong type, a fraction where an integer is
 *    required or a negative where a count is required throws Error saying what was
 *    expected and what was found ("expected an integer, found 3.5"). Plain
 *    nlohmann::ordered_json access (operator[] on a const value, get<int> ()) does not
 *    check, or throws nlohmann's own exceptions: use these on anything read from a file.
 *  - dump: pretty-printed like nlohmann's dump (indent) except that short arrays of
 *    numbers stay on one line, so that matrices read as matrices; numbers are written by
 *    nlohmann (integers as integers, doubles so that they read back exactly, non-finite
 *    ones as null).
 *
 * Only <nlohmann/json_fwd.hpp> is included here; include <nlohmann/json.hpp> to use the
 * values.
 */
#pragma once

#include <pcl_subsym/error.h>

#include <nlohmann/json_fwd.hpp>

#include <cstddef>
#include <cstdint>
#include <string>

namespace pcl_subsym
{
namespace json
{

/** \brief Thrown by parse on malformed text, and by the checked accessors on a missing
  * member or a type mismatch. what() says where ("line 3, column 14: …") or what was
  * expected. */
class Error : public pcl_subsym::Error
{
public:
  explicit Error (const std::string& what) : pcl_subsym::Error (what) {}
};

/** \brief Parse text. \throws Error "line L, column C: …" on malformed input, trailing
  * text, a duplicate key, a byte order mark, nesting deeper than 256 levels or a number
  * beyond the range of a double. */
nlohmann::ordered_json
parse (const std::string& text);

/** \brief Read and parse a file. \throws Error "FILE: …" on I/O or syntax errors. */
nlohmann::ordered_json
parseFile (const std::string& path);

/** \brief Serialise. indent < 0 gives one line; otherwise one member or element a line,
  * indented by that many spaces a level, except arrays of at most 16 numbers, booleans
  * or nulls, which stay on one line ("[1.0, 0.0, 2.5]"). Strings that are not UTF-8 are
  * written with U+FFFD in place of the bad bytes. */
std::string
dump (const nlohmann::ordered_json& value, int indent = 2);

/** \brief A double in the shortest form that reads back exactly, integral values as
  * integers ("3", "0.1", "1e+20"), for messages. */
std::string
formatNumber (double d);

/** \brief "null", "a boolean", "a number", "a string", "an array" or "an object". */
const char*
typeName (const nlohmann::ordered_json& value);

/** \brief The member key of an object. \throws Error when value is not an object or has
  * no such member. */
const nlohmann::ordered_json&
at (const nlohmann::ordered_json& object, const std::string& key);

/** \brief Element index of an array. \throws Error when value is not an array or index
  * is out of range. */
const nlohmann::ordered_json&
at (const nlohmann::ordered_json& array, std::size_t index);

/** \brief The member key of an object, nullptr when value is not an object or has none. */
const nlohmann::ordered_json*
find (const nlohmann::ordered_json& object, const std::string& key);

/** \brief value itself, checked to be an array (for range-for over its elements).
  * \throws Error otherwise. */
const nlohmann::ordered_json&
array (const nlohmann::ordered_json& value);

/** \brief value itself, checked to be an object. \throws Error otherwise. */
const nlohmann::ordered_json&
object (const nlohmann::ordered_json& value);

/** \brief Typed reads. \throws Error naming the expected type and what was found. */
bool
asBool (const nlohmann::ordered_json& value);

/** \brief Any number (an integer reads as a double). */
double
asNumber (const nlohmann::ordered_json& value);

/** \brief An integer: an integer number, or a double with an integral value below 9e15
  * in magnitude (1e2, 3.0); 3.5, a string or an integer beyond 64 bits throw. */
long long
asInt (const nlohmann::ordered_json& value);

/** \brief A non-negative integer (as asInt, and a negative one throws). */
std::uint64_t
asUnsigned (const nlohmann::ordered_json& value);

const std::string&
asString (const nlohmann::ordered_json& value);

} // namespace json
} // namespace pcl_subsym
