#pragma once
// Where tangle's shipped data lives at run time: sensor presets and meshes (assets/), built-in
// scene specs (specs/), sweep specs (sweeps/), perception parameter files (params/) and the
// plotting scripts (scripts/). The same layout exists in an installed tree
// (<prefix>/share/tangle) and in every build tree (<build>/share/tangle, links into the
// sources made at configure time), so nothing depends on where the sources were.
#include <filesystem>

namespace tangle {

/// The data folder, looked up in this order:
///  1. the TANGLE_DATA_DIR environment variable (an error if it is set to anything else);
///  2. `share/tangle` beside or above the binary that holds this code (the program, or the
///     Python extension module), up to four folders up — the build tree and any install
///     prefix, wherever it was moved;
///  3. the install prefix's `share/tangle` chosen at configure time (programs of other
///     projects linked against an installed tangle).
/// A folder counts only if it holds the `tangle.data` marker file. Throws InputError naming
/// the places tried when none does.
std::filesystem::path DataDir();

}  // namespace tangle
