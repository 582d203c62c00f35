#pragma once
// A number as people read it in messages and descriptions: up to 10
// significant digits, no trailing zeros (45, 0.7, 64.28571429, 1.014e+11).
#include <charconv>
#include <cmath>
#include <sstream>
#include <string>

namespace driveby {

inline std::string readable_number(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

/// The shortest text that reads back to the same double (std::to_chars):
/// 0.1, 1e-05, 45, 0.30000000000000004; what results files and echoed
/// options use, so a value read back is the value written. Any NaN is
/// "nan" (to_chars would keep its sign bit), infinities "inf" / "-inf".
inline void append_shortest(std::string& out, double v) {
  if (std::isnan(v)) {
    out += "nan";
    return;
  }
  char buf[32];  // the longest double, -2.2250738585072014e-308, is 24 characters
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

inline std::string shortest_number(double v) {
  std::string s;
  append_shortest(s, v);
  return s;
}

}  // namespace driveby
