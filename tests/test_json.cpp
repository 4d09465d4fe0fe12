#include <gtest/gtest.h>
#include <pcl_subsym/io/json.h>
#include <cmath>
#include <limits>

using pcl_subsym::json::Value;
using pcl_subsym::json::Error;

TEST (Json, RoundTripKeepsOrderTypesAndExactDoubles)
{
  Value v = Value::object ();
  v["zeta"] = 1;
  v["alpha"] = 0.1;
  v["name"] = "a \"quoted\"\n\\ line";
  v["flag"] = true;
  v["none"] = nullptr;
  v["list"] = Value::numbers (std::vector<double>{1.0 / 3.0, -2.5e-300, 7});
  Value nested = Value::array ();
  nested.push_back (Value::object ());
  v["nested"] = nested;
  for (int indent : {-1, 0, 2}) {
    const Value back = Value::parse (v.dump (indent));
    ASSERT_EQ (back.size (), 7u);
    EXPECT_EQ (back.members ()[0].first, "zeta");
    EXPECT_EQ (back.members ()[1].first, "alpha");
    EXPECT_EQ (back.at ("zeta").asInt (), 1);
    EXPECT_EQ (back.at ("alpha").asNumber (), 0.1);
    EXPECT_EQ (back.at ("name").asString (), "a \"quoted\"\n\\ line");
    EXPECT_TRUE (back.at ("flag").asBool ());
    EXPECT_TRUE (back.at ("none").isNull ());
    EXPECT_EQ (back.at ("list")[0].asNumber (), 1.0 / 3.0);
    EXPECT_EQ (back.at ("list")[1].asNumber (), -2.5e-300);
    EXPECT_TRUE (back.at ("nested")[0].isObject ());
  }
}

TEST (Json, IntegersPrintAsIntegers)
{
  EXPECT_EQ (Value (100000).dump (), "100000");
  EXPECT_EQ (Value (-3.0).dump (), "-3");
  EXPECT_EQ (Value (2.5).dump (), "2.5");
  EXPECT_EQ (Value (1e20).dump (), "1e+20");
}

TEST (Json, NonFiniteNumbersBecomeNull)
{
  Value v = Value::array ();
  v.push_back (std::numeric_limits<double>::quiet_NaN ());
  v.push_back (std::numeric_limits<double>::infinity ());
  EXPECT_EQ (v.dump (-1), "[null,null]");
}

TEST (Json, UnicodeEscapes)
{
  EXPECT_EQ (Value::parse ("\"\\u00e9\\ud83d\\ude00\"").asString (), "\xc3\xa9\xf0\x9f\x98\x80");
}

TEST (Json, MalformedTextNamesLineAndColumn)
{
  try {
    Value::parse ("{\n  \"a\": 1,\n  \"b\" 2\n}");
    FAIL () << "no exception";
  }
  catch (const Error& e) {
    EXPECT_NE (std::string (e.what ()).find ("line 3, column 7"), std::string::npos) << e.what ();
  }
  for (const char* bad : {"", "{", "[1,]", "{\"a\":1,}", "01", "1.", "tru", "\"abc", "{\"a\":1}x",
                          "{\"a\":1,\"a\":2}", "[1 2]", "-", "1e"})
    EXPECT_THROW (Value::parse (bad), Error) << bad;
}

TEST (Json, TypedAccessorsRejectMismatch)
{
  const Value v = Value::parse ("{\"n\": 1.5, \"s\": \"x\"}");
  EXPECT_THROW (v.at ("n").asString (), Error);
  EXPECT_THROW (v.at ("n").asInt (), Error);
  EXPECT_THROW (v.at ("s").asNumber (), Error);
  EXPECT_THROW (v.at ("missing"), Error);
  EXPECT_THROW (v[0], Error);
}
