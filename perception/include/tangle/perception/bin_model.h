#pragma once
// What a calibrated picking cell knows about its bin: where it is and how large its inside
// is. Optional input of both pipelines (Pipeline::RunInBin): with it the floor and the walls
// are removed by geometry instead of being searched for, which matters when a full bin hides
// its floor. Read from a scene's truth.json (its bin and sensor pose) or from a small JSON
// file of its own:
//   { "format": "tangle-bin", "version": 1,
//     "T_camera_bin": [[r00, r01, r02, tx], [..], [..], [0, 0, 0, 1]] (rigid, 4 rows of 4),
//     "length_m": 0.55, "width_m": 0.37, "height_m": 0.20 }
// The bin frame is the world frame of a tangle scene (DESIGN §3): origin at the centre of the
// inside floor, z up, x along the length.
#include <filesystem>
#include <string>

#include <Eigen/Core>

#include "tangle/scenes/ground_truth.h"

namespace tangle {

struct BinModel {
  /// Maps bin-frame points to the camera frame (OpenCV: z forward).
  Eigen::Matrix4d T_camera_bin = Eigen::Matrix4d::Identity();
  double length_m = 0;  ///< [m] inside extent along bin x
  double width_m = 0;   ///< [m] inside extent along bin y
  double height_m = 0;  ///< [m] wall height above the inside floor

  /// The inside floor n·p + d = 0 in the camera frame, n unit and towards the sensor.
  Eigen::Vector4d FloorPlane() const;
  /// Throws InputError "<where>: <field> = <value>: <why>" for a non-rigid or non-finite
  /// transform or a non-positive extent.
  void Validate(const std::string& where) const;
};

/// The bin of a scene's ground truth, in its sensor's camera frame.
BinModel BinModelFromTruth(const GroundTruth& truth);

/// A truth.json (recognised by its "tubes" and "sensor") or a tangle-bin file. Throws
/// InputError naming the file, the field and the value.
BinModel ReadBinModel(const std::filesystem::path& path);
BinModel BinModelFromJsonText(const std::string& text, const std::string& source_name);
std::string BinModelToJsonText(const BinModel& bin);

}  // namespace tangle
