#pragma once
// glTF 2.0 in and out (tinygltf): the settled scene as scene.glb (DESIGN §7), and tube or bin
// meshes from assets/ or a user's file.
//
// Tube centrelines travel in a node's `extras`, in the node's frame and the file's units
// (metres):
//   "radius_m": 0.0125,
//   "centreline": [[x, y, z], ...]                      a chain of points, or
//   "centreline_nodes": [[x, y, z], ...], "centreline_segments": [[i, j], ...]   a tree.
// WriteSceneGlb writes the second form for every tube (plus "tube_id").
//
// Up axis: glTF 2.0 is +Y up, tangle's world (DESIGN §3) +Z up. Files written here have one
// root node, kWorldNodeName, whose matrix GltfFromTangleWorld() maps tangle's world into
// glTF's (X, Y, Z) = (x, z, -y); every mesh node is its child with its tangle matrix, so a
// glTF viewer or Blender's importer shows the bin opening upwards. The reader applies the
// inverse to every file it reads (every glTF file is Y up), so node matrices come back in
// tangle's world, bit for bit for files written here.
#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include "tangle/scenes/ground_truth.h"
#include "tangle/scenes/tube.h"
#include "tangle/sim/mesh.h"

namespace tangle {

/// Name of the root node of files written here.
inline constexpr const char* kWorldNodeName = "tangle_world_z_up";

/// The root node's matrix: tangle's Z-up world in glTF's Y-up world, (X, Y, Z) = (x, z, -y)
/// (a rotation of -90 degrees about x). Blender's importer applies its inverse.
Eigen::Matrix4d GltfFromTangleWorld();

struct GlbNode {
  std::string name;
  /// World matrix of the node in tangle's Z-up world: parents composed, then glTF's Y-up
  /// world mapped back by the inverse of GltfFromTangleWorld(). For files from WriteSceneGlb
  /// it is rigid and equals T_world_tube to the last bit of the double.
  Eigen::Matrix4d matrix_world = Eigen::Matrix4d::Identity();
  TriangleMesh mesh;  ///< all triangle primitives of the node's mesh, in the node frame
  std::array<float, 4> base_colour{0.8f, 0.8f, 0.8f, 1.0f};  ///< RGBA, linear
  bool has_centreline = false;
  TubeGeometry centreline;  ///< from extras, in the node frame (valid when has_centreline)

  /// matrix_world as a Pose (exact when the matrix is rigid).
  Pose T_world_node() const {
    Pose T;
    T.matrix() = matrix_world;
    return T;
  }
};

struct GlbScene {
  std::vector<GlbNode> nodes;  ///< nodes with a mesh, in file order
  /// The node called `name`, or nullptr.
  const GlbNode* Find(const std::string& name) const;
};

/// Writes `truth` as glTF 2.0 binary: under the root kWorldNodeName, a node "bin" (BinMesh,
/// identity) and one node
/// "tube_<id>" per tube with its TubeMesh in the tube frame, T_world_tube as the node matrix
/// and the centreline in extras; every tube a material of its own colour (hues spread by the
/// golden ratio). Atomic (WriteFileAtomic). Throws InputError if the folder is missing or a
/// tube is invalid.
void WriteSceneGlb(const std::filesystem::path& path, const GroundTruth& truth,
                   double max_surface_error_m = 0.0002);

/// Writes any GlbScene (node matrices rigid or not) as .glb, atomically. Used to make assets.
void WriteGlb(const std::filesystem::path& path, const GlbScene& scene);

/// Reads a .glb or .gltf (by content). Only triangle primitives with float positions;
/// normals computed (area-weighted) where absent. Throws InputError naming the file and
/// what is wrong (tinygltf's message, a missing accessor, an unsupported type).
GlbScene ReadSceneGlb(const std::filesystem::path& path);

/// The tube of the `mesh` generator: the first node of the file whose name starts with
/// "tube", else the first node with a mesh; its vertices mapped by the node's world matrix.
/// Centreline: from the node's extras when present (radius_m, if absent, is the median
/// distance of the vertices from it). Otherwise derived, which suits tubes whose centreline
/// is monotone along their longest principal axis (straight or gently bent): the surface is
/// sampled evenly by area, nodes are the centroids of slices across that axis every
/// kDerivedNodeSpacingRadii radii (clear of the caps), the end segments are extended to one
/// radius short of the farthest surface point (hemispherical caps), and the radius is the
/// median distance of the surface samples from that polyline. Throws InputError if the file
/// has no mesh, the mesh is not elongated, or the centreline is invalid.
TubeGeometry ReadTubeGltf(const std::filesystem::path& path);

/// Slice spacing of a derived centreline, in tube radii.
constexpr double kDerivedNodeSpacingRadii = 4.0;

}  // namespace tangle
