#pragma once
// Checked reading of JSON objects into structs, shared by every file format of the libraries
// (scene specs, sensors, truth, pipeline parameters); not a user API. Every error names the
// source file, the JSON pointer of the field and the value found.
#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "tangle/scenes/error.h"
#include "tangle/scenes/geometry.h"

namespace tangle::detail {

using Json = nlohmann::json;

/// Parses text (comments allowed); throws InputError "<source>: line L, column C: ...".
Json ParseJson(const std::string& text, const std::string& source);

class ObjectReader {
 public:
  ObjectReader(const Json& object, std::string source, std::string pointer);

  /// Optional fields: leave `out` unchanged when absent.
  void Get(const std::string& key, double& out);
  void Get(const std::string& key, int& out);
  void Get(const std::string& key, bool& out);
  void Get(const std::string& key, std::string& out);
  void Get(const std::string& key, std::uint64_t& out);
  void Get(const std::string& key, Vec3& out);
  void Get(const std::string& key, Pose& out);
  /// An angle field `<stem>_rad`; also accepts `<stem>_deg` (degrees, for people typing).
  void GetAngle(const std::string& key_rad, double& out);
  /// A field typed in degrees (key `<stem>_deg`) into an angle in radians.
  void GetDegrees(const std::string& key_deg, double& out_rad);
  /// A required field: throws when absent.
  void Require(const std::string& key) const;
  bool Has(const std::string& key) const;
  /// A nested object (throws if present but not an object). Marks the key as used.
  ObjectReader Child(const std::string& key);
  const Json* Raw(const std::string& key);  ///< marks used; nullptr if absent
  /// Throws for any key not read.
  void Finish() const;

  const std::string& source() const { return source_; }
  std::string PointerOf(const std::string& key) const { return pointer_ + "/" + key; }
  [[noreturn]] void Fail(const std::string& key, const std::string& expected,
                         const Json& value) const;

 private:
  const Json* Find(const std::string& key);
  const Json& object_;
  std::string source_;
  std::string pointer_;
  std::set<std::string> used_;
};

Json PoseToJson(const Pose& T);
Json Vec3ToJson(const Vec3& v);
[[noreturn]] void FailAt(const std::string& source, const std::string& pointer,
                         const std::string& message);

}  // namespace tangle::detail
