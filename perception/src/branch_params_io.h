// The "branches" section (BranchParams) of both parameter files, paper.json and
// organized.json: read and written by the same two functions so the files cannot drift.
#pragma once

#include <nlohmann/json.hpp>

#include "tangle/perception/params.h"
#include "tangle/scenes/json_reader.h"

namespace tangle::detail {

/// Reads top["branches"] when present (every key optional, unknown keys rejected).
void ReadBranchParams(ObjectReader& top, BranchParams* b);
/// Every field, the angle in degrees.
nlohmann::ordered_json BranchParamsJson(const BranchParams& b);

}  // namespace tangle::detail
