// Range checks shared by the parameter files of both pipelines (params.cpp for `paper`,
// organized_params.cpp for `organized`). A failed check throws one InputError
// "<prefix><field> = <value>: <why>", the message the CLI prints as its one error line.
#pragma once

#include <cmath>
#include <sstream>
#include <string>

#include "tangle/scenes/error.h"

namespace tangle::detail {

constexpr double kDegPerRad = 180.0 / 3.14159265358979323846;

/// A value as written in error messages: 10 significant digits.
inline std::string Num(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

/// Radians to degrees for writing, rounded to 1e-9° so that "15" stays 15 after the round
/// trip deg -> rad -> deg instead of 14.999999999999998.
inline double RoundedDegrees(double rad) { return std::round(rad * kDegPerRad * 1e9) / 1e9; }

class ParamChecks {
 public:
  constexpr explicit ParamChecks(const char* prefix) : prefix_(prefix) {}

  [[noreturn]] void Fail(const std::string& field, const std::string& value,
                         const std::string& why) const {
    throw InputError(prefix_ + field + " = " + value + ": " + why);
  }
  void Positive(const std::string& field, double v) const {
    if (!(std::isfinite(v) && v > 0)) Fail(field, Num(v), "must be finite and > 0");
  }
  void Positive(const std::string& field, int v) const {
    if (v <= 0) Fail(field, std::to_string(v), "must be > 0");
  }
  void NonNegative(const std::string& field, double v) const {
    if (!(std::isfinite(v) && v >= 0)) Fail(field, Num(v), "must be finite and >= 0");
  }
  void NonNegative(const std::string& field, int v) const {
    if (v < 0) Fail(field, std::to_string(v), "must be >= 0");
  }
  /// lo <= v <= hi; `range` is how the message writes the interval, e.g. "[0, 1]".
  void In(const std::string& field, double v, double lo, double hi, const char* range) const {
    if (!(std::isfinite(v) && v >= lo && v <= hi)) {
      Fail(field, Num(v), std::string("must be in ") + range);
    }
  }
  void Probability(const std::string& field, double v) const {
    if (!(std::isfinite(v) && v > 0 && v < 1)) Fail(field, Num(v), "must be in (0, 1)");
  }
  /// An angle strictly between 0° and 90°, given in radians and reported in degrees (the
  /// files write degrees).
  void AngleBelowRight(const std::string& field, double rad) const {
    if (!(std::isfinite(rad) && rad > 0 && rad < 1.5707963267948966)) {
      Fail(field, Num(rad * kDegPerRad), "must be in (0°, 90°)");
    }
  }

 private:
  const char* prefix_;
};

}  // namespace tangle::detail
