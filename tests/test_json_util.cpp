// Our JSON helpers (io/json_util.h) on top of nlohmann::ordered_json: what they refuse
// beyond nlohmann's parser, the messages of the checked reads, and the layout of dump.
#include <gtest/gtest.h>
#include <pcl_subsym/io/json_util.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include <unistd.h>

namespace json = pcl_subsym::json;
using nlohmann::ordered_json;

namespace
{
/** what() of the json::Error f throws, "" (and a failure) when it throws none. */
template <typename F>
std::string
errorOf (F f)
{
  try {
    f ();
  }
  catch (const json::Error& e) {
    return e.what ();
  }
  ADD_FAILURE () << "no json::Error";
  return "";
}

bool
contains (const std::string& text, const std::string& part)
{
  return text.find (part) != std::string::npos;
}
} // namespace

TEST (JsonUtil, RoundTripKeepsOrderTypesAndExactDoubles)
{
  ordered_json v = ordered_json::object ();
  v["zeta"] = 1;
  v["alpha"] = 0.1;
  v["name"] = "a \"quoted\"\n\\ line";
  v["flag"] = true;
  v["none"] = nullptr;
  v["list"] = std::vector<double>{1.0 / 3.0, -2.5e-300, 7};
  v["nested"] = ordered_json::array ({ordered_json::object ()});
  for (int indent : {-1, 0, 2}) {
    const ordered_json back = json::parse (json::dump (v, indent));
    ASSERT_EQ (back.size (), 7u);
    EXPECT_EQ (back.begin ().key (), "zeta");
    EXPECT_EQ ((++back.begin ()).key (), "alpha");
    EXPECT_EQ (json::asInt (json::at (back, "zeta")), 1);
    EXPECT_EQ (json::asNumber (json::at (back, "alpha")), 0.1);
    EXPECT_EQ (json::asString (json::at (back, "name")), "a \"quoted\"\n\\ line");
    EXPECT_TRUE (json::asBool (json::at (back, "flag")));
    EXPECT_TRUE (json::at (back, "none").is_null ());
    EXPECT_EQ (json::asNumber (json::at (json::at (back, "list"), 0)), 1.0 / 3.0);
    EXPECT_EQ (json::asNumber (json::at (json::at (back, "list"), 1)), -2.5e-300);
    EXPECT_EQ (json::asNumber (json::at (json::at (back, "list"), 2)), 7.0);
    EXPECT_TRUE (json::at (json::at (back, "nested"), 0).is_object ());
    EXPECT_EQ (back, v);
  }
}

TEST (JsonUtil, IntegersPrintAsIntegersAndDoublesAsDoubles)
{
  EXPECT_EQ (json::dump (ordered_json (100000)), "100000");
  EXPECT_EQ (json::dump (ordered_json (-3)), "-3");
  EXPECT_EQ (json::dump (ordered_json (std::size_t (1) << 40)), "1099511627776");
  EXPECT_EQ (json::dump (ordered_json (-3.0)), "-3.0");
  EXPECT_EQ (json::dump (ordered_json (2.5)), "2.5");
  EXPECT_EQ (json::dump (ordered_json (1e20)), "1e+20");
  EXPECT_EQ (json::dump (ordered_json (0.1)), "0.1");
  // What a file says is what it reads back as: 3 an integer, 3.0 a double.
  EXPECT_TRUE (json::parse ("3").is_number_integer ());
  EXPECT_TRUE (json::parse ("3.0").is_number_float ());
  EXPECT_EQ (json::dump (json::parse ("[3, 3.0, -0, 1e2]"), -1), "[3,3.0,0,100.0]");
}

TEST (JsonUtil, NonFiniteNumbersBecomeNull)
{
  const ordered_json v =
      std::vector<double>{std::numeric_limits<double>::quiet_NaN (), std::numeric_limits<double>::infinity (),
                          -std::numeric_limits<double>::infinity ()};
  EXPECT_EQ (json::dump (v, -1), "[null,null,null]");
}

TEST (JsonUtil, ShortArraysOfNumbersStayOnOneLine)
{
  ordered_json v = ordered_json::object ();
  v["transform"] = ordered_json::array ({std::vector<double>{1, 0, 0, 2.5}, std::vector<double>{0, 1, 0, 0}});
  v["flags"] = {true, nullptr, 3};
  v["names"] = ordered_json::array ({"a", "b"});
  v["empty_array"] = ordered_json::array ();
  v["empty_object"] = ordered_json::object ();
  v["long"] = std::vector<int> (17, 1);
  const std::string expected = "{\n"
                               "  \"transform\": [\n"
                               "    [1.0, 0.0, 0.0, 2.5],\n"
                               "    [0.0, 1.0, 0.0, 0.0]\n"
                               "  ],\n"
                               "  \"flags\": [true, null, 3],\n"
                               "  \"names\": [\n"
                               "    \"a\",\n"
                               "    \"b\"\n"
                               "  ],\n"
                               "  \"empty_array\": [],\n"
                               "  \"empty_object\": {},\n"
                               "  \"long\": [\n" +
                               [] {
                                 std::string rows;
                                 for (int i = 0; i < 17; ++i)
                                   rows += std::string ("    1") + (i < 16 ? ",\n" : "\n");
                                 return rows;
                               }() +
                               "  ]\n"
                               "}";
  EXPECT_EQ (json::dump (v), expected);
  EXPECT_EQ (json::dump (v, -1).find (' '), std::string::npos) << json::dump (v, -1);
  EXPECT_EQ (json::dump (v["transform"], 0), "[\n[1.0, 0.0, 0.0, 2.5],\n[0.0, 1.0, 0.0, 0.0]\n]");
}

TEST (JsonUtil, StringsAreEscapedAndBadUtf8Replaced)
{
  EXPECT_EQ (json::dump (ordered_json ("tab\there \x01 \"q\" \\ /")), "\"tab\\there \\u0001 \\\"q\\\" \\\\ /\"");
  EXPECT_EQ (json::asString (json::parse ("\"\\u00e9\\ud83d\\ude00\"")), "\xc3\xa9\xf0\x9f\x98\x80");
  // A file name that is not UTF-8 still makes a valid document.
  const std::string written = json::dump (ordered_json ("caf\xe9.pcd"));
  EXPECT_EQ (written, "\"caf\xef\xbf\xbd.pcd\"");
  EXPECT_EQ (json::asString (json::parse (written)), "caf\xef\xbf\xbd.pcd");
}

TEST (JsonUtil, MalformedTextNamesLineAndColumn)
{
  EXPECT_TRUE (contains (errorOf ([] { json::parse ("{\n  \"a\": 1,\n  \"b\" 2\n}"); }), "line 3, column 7: "));
  EXPECT_TRUE (contains (errorOf ([] { json::parse ("{\"normals\": {\"k\": 8,}}"); }), "line 1, column 21: "));
  for (const char* bad : {"",
                          "{",
                          "[1,]",
                          "{\"a\":1,}",
                          "01",
                          "1.",
                          "tru",
                          "\"abc",
                          "{\"a\":1}x",
                          "[1 2]",
                          "-",
                          "1e",
                          "[1] [2]",
                          "{'a': 1}",
                          "[NaN]",
                          "[Infinity]",
                          "[+1]",
                          "[.5]",
                          "[0x10]",
                          "\"\\x41\"",
                          "\"\\u12\"",
                          "\"tab\there\"",
                          "// c\n{}",
                          "\"\\ud800\"",
                          "\"\\udc00x\"",
                          "\"\xff\""})
    EXPECT_TRUE (contains (errorOf ([&] { json::parse (bad); }), "line 1, column ")) << bad;
  // A megabyte of unterminated string does not make a megabyte message.
  EXPECT_LT (errorOf ([] { json::parse ("\"" + std::string (1 << 20, 'x')); }).size (), 200u);
}

TEST (JsonUtil, DuplicateKeysAreRefused)
{
  const std::string e = errorOf ([] { json::parse ("{\"general\": {\"seed\": 1,\n \"seed\": 2}}"); });
  EXPECT_TRUE (contains (e, "line 2, column ")) << e;
  EXPECT_TRUE (contains (e, "duplicate key \"seed\"")) << e;
  EXPECT_TRUE (contains (errorOf ([] { json::parse ("{\"a\": 1, \"a\": 1}"); }), "duplicate key \"a\""));
  // The same key in different objects is fine.
  EXPECT_NO_THROW (json::parse ("{\"a\": {\"k\": 1}, \"b\": {\"k\": 2}, \"c\": [{\"k\": 3}, {\"k\": 4}]}"));
}

TEST (JsonUtil, ByteOrderMarkIsRefused)
{
  EXPECT_TRUE (contains (errorOf ([] { json::parse ("\xef\xbb\xbf{}"); }), "line 1, column 1: "));
}

TEST (JsonUtil, NestingDeeperThan256IsRefused)
{
  const auto nested = [] (int n) { return std::string (n, '[') + std::string (n, ']'); };
  EXPECT_NO_THROW (json::parse (nested (257))); // the innermost array is 256 levels down
  EXPECT_TRUE (contains (errorOf ([&] { json::parse (nested (258)); }), "nesting too deep"));
  EXPECT_TRUE (contains (errorOf ([&] { json::parse (nested (3000)); }), "line 1, column 258: nesting too deep"));
  EXPECT_NO_THROW (json::parse (std::string (256, '[') + "1" + std::string (256, ']')));
  EXPECT_THROW (json::parse (std::string (257, '[') + "1" + std::string (257, ']')), json::Error);
  std::string objects;
  for (int i = 0; i < 255; ++i)
    objects += "{\"a\":";
  EXPECT_NO_THROW (json::parse (objects + "1" + std::string (255, '}')));
}

TEST (JsonUtil, NumbersBeyondADoubleAreRefused)
{
  EXPECT_TRUE (
      contains (errorOf ([] { json::parse ("  {\"x\":\n\n   1e999 }"); }), "line 3, column 9: number out of range"));
  EXPECT_TRUE (contains (errorOf ([] { json::parse ("[-1e999]"); }), "number out of range"));
  EXPECT_TRUE (contains (errorOf ([] { json::parse ("[1e-400]"); }), "number out of range"));
  EXPECT_TRUE (contains (errorOf ([] { json::parse ("{\"a\": 25e-500}"); }), "number out of range"));
  // Zeros, subnormals and integers beyond 64 bits (read as doubles) are numbers.
  const ordered_json ok = json::parse ("[0e999, 0.0e-400, -0.0, -1e-320, 123456789012345678901234567890]");
  EXPECT_EQ (json::asNumber (json::at (ok, 3)), -1e-320);
  EXPECT_EQ (json::asNumber (json::at (ok, 4)), 1.2345678901234568e29);
}

TEST (JsonUtil, TypedReadsRejectMismatchWithClearMessages)
{
  const ordered_json v = json::parse ("{\"n\": 1.5, \"s\": \"x\", \"i\": 3, \"f\": 3.0, \"e\": 1e2, \"neg\": -3, "
                                      "\"big\": 18446744073709551615, \"huge\": 1e16, \"b\": true, \"a\": [1]}");
  EXPECT_EQ (errorOf ([&] { json::asInt (json::at (v, "n")); }), "expected an integer, found 1.5");
  EXPECT_EQ (errorOf ([&] { json::asInt (json::at (v, "s")); }), "expected an integer, found a string");
  EXPECT_EQ (errorOf ([&] { json::asInt (json::at (v, "huge")); }), "expected an integer, found 1e+16");
  EXPECT_TRUE (contains (errorOf ([&] { json::asInt (json::at (v, "big")); }), "18446744073709551615"));
  EXPECT_EQ (json::asInt (json::at (v, "i")), 3);
  EXPECT_EQ (json::asInt (json::at (v, "f")), 3);
  EXPECT_EQ (json::asInt (json::at (v, "e")), 100);
  EXPECT_EQ (json::asInt (json::at (v, "neg")), -3);
  EXPECT_EQ (errorOf ([&] { json::asUnsigned (json::at (v, "neg")); }), "expected a non-negative integer, found -3");
  EXPECT_EQ (errorOf ([&] { json::asUnsigned (json::at (v, "n")); }), "expected an integer, found 1.5");
  EXPECT_EQ (json::asUnsigned (json::at (v, "big")), 18446744073709551615ull);
  EXPECT_EQ (json::asUnsigned (json::at (v, "f")), 3u);
  // An integer is a number.
  EXPECT_EQ (json::asNumber (json::at (v, "i")), 3.0);
  EXPECT_EQ (errorOf ([&] { json::asNumber (json::at (v, "s")); }), "expected a number, found a string");
  EXPECT_EQ (errorOf ([&] { json::asString (json::at (v, "n")); }), "expected a string, found a number");
  EXPECT_EQ (errorOf ([&] { json::asBool (json::at (v, "i")); }), "expected a boolean, found a number");
  EXPECT_TRUE (json::asBool (json::at (v, "b")));
  EXPECT_EQ (errorOf ([&] { json::array (json::at (v, "b")); }), "expected an array, found a boolean");
  EXPECT_EQ (errorOf ([&] { json::object (json::at (v, "a")); }), "expected an object, found an array");
}

TEST (JsonUtil, CheckedAccessSaysWhatIsMissing)
{
  const ordered_json v = json::parse ("{\"list\": [1, 2], \"s\": \"x\"}");
  EXPECT_EQ (errorOf ([&] { json::at (v, "missing"); }), "missing key \"missing\"");
  EXPECT_EQ (errorOf ([&] { json::at (v, 0); }), "expected an array, found an object");
  EXPECT_EQ (errorOf ([&] { json::at (json::at (v, "list"), 2); }), "index 2 out of range (size 2)");
  EXPECT_EQ (errorOf ([&] { json::at (json::at (v, "s"), "k"); }), "expected an object, found a string");
  EXPECT_EQ (json::asInt (json::at (json::at (v, "list"), 1)), 2);
  EXPECT_EQ (json::find (v, "missing"), nullptr);
  EXPECT_EQ (json::find (json::at (v, "s"), "k"), nullptr);
  ASSERT_NE (json::find (v, "s"), nullptr);
  EXPECT_EQ (json::asString (*json::find (v, "s")), "x");
}

TEST (JsonUtil, ParseFileNamesTheFile)
{
  char dir_template[] = "/tmp/pcl_subsym_json_XXXXXX";
  ASSERT_NE (::mkdtemp (dir_template), nullptr);
  const std::string dir = dir_template, good = dir + "/good.json", bad = dir + "/bad.json";
  std::ofstream (good) << "{\"a\": [1, 2.5]}\n";
  std::ofstream (bad) << "{\n\"a\": [1, 2.5,]}\n";
  EXPECT_EQ (json::asNumber (json::at (json::at (json::parseFile (good), "a"), 1)), 2.5);
  EXPECT_EQ (errorOf ([&] { json::parseFile (bad); }).rfind (bad + ": line 2, column 14: ", 0), 0u)
      << errorOf ([&] { json::parseFile (bad); });
  EXPECT_EQ (errorOf ([&] { json::parseFile (dir + "/none.json"); }), dir + "/none.json: cannot open file");
  std::remove (good.c_str ());
  std::remove (bad.c_str ());
  ::rmdir (dir.c_str ());
}

TEST (JsonUtil, FormatNumberIsShortAndIntegral)
{
  EXPECT_EQ (json::formatNumber (3.0), "3");
  EXPECT_EQ (json::formatNumber (-0.0), "0");
  EXPECT_EQ (json::formatNumber (100000.0), "100000");
  EXPECT_EQ (json::formatNumber (0.1), "0.1");
  EXPECT_EQ (json::formatNumber (1e20), "1e+20");
  EXPECT_EQ (json::formatNumber (std::nan ("")), "null");
}
