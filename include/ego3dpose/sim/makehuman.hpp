#pragma once
// Human-looking people from MakeHuman's CC0 assets (the hm08 pack of
// ../shared/data/body/makehuman, whose MANIFEST.md lists every file): readers for its file
// formats, its macro modifiers, and bodies built from them for the renderer.
//
// Formats (all text; MakeHuman's own frame: decimetres, y up, the body facing +z, its left on +x):
//  - .obj      the base mesh and every proxy's mesh: v, vt (v up), f (any polygon; fanned into
//              triangles), g groups; the base mesh's helper-* and joint-* groups are not skin.
//  - .target   a morph: "vertex dx dy dz" lines; gzipped as .target.gz in the pack.
//  - .mhskel   JSON: bones (parent, head and tail joint names) and joints (lists of base-mesh
//              vertices whose mean is the joint).
//  - .mhw      JSON: per bone, [vertex, weight] pairs (weights not normalised).
//  - .mhclo    a proxy (clothes, shoes, hair, eyebrows) bound to the base mesh: after "verts",
//              per proxy vertex either one base vertex or three with weights and an offset whose
//              axes scale with the distance of the x_scale / y_scale / z_scale vertex pairs;
//              after "delete_verts", base vertices (and "a - b" ranges) the proxy covers.
//  - .mhmat    a material: "key value" lines (diffuseColor, diffuseTexture, transparent, ...).
//  - modeling_modifiers.json  the modifier groups; its macrodetails groups name the macro
//              variables the targets' weights below model.
// A malformed or truncated file throws AssetError naming the file and the line (JSON files: the
// parser's line and column, or the key that is wrong).
//
// Macro modifiers. Each macro target's weight is the product of the weights of the factors its
// file name lists ("universal-female-young-averagemuscle-maxweight", "african-male-old",
// "female-young-minmuscle-averageweight-maxheight", "...-idealproportions"):
//   gender g:  female 1 − g, male g;
//   age a (adults: 0.5 = 25 years .. 1 = 90 years): young 2(1 − a), old 2a − 1;
//   muscle m, weight w:  min max(0, 1 − 2m), max max(0, 2m − 1), average 1 − min − max;
//   height h, proportions p:  minheight max(0, 1 − 2h), maxheight max(0, 2h − 1); uncommon
//     max(0, 1 − 2p), ideal max(0, 2p − 1) (their average is the unmorphed mesh: no target);
//   african / asian / caucasian: the ethnic mix, normalised to sum 1.
// So the universal targets' weights and the ethnic targets' weights each sum to 1 over their
// group, the height targets' to |2h − 1| and the proportions targets' to |2p − 1| (tested).
// Child and baby targets (ages below 25) are not in the pack: ages stay adult.
//
// Bodies. A MakeHumanPack reads the pack once; build() morphs the base mesh by a look's
// sliders, matches its standing height to the subject's with the height slider (and a uniform
// scale for what the slider's range cannot reach), places our joints at the skeleton's
// vertex-group means, collapses the .mhw skin weights onto the UE-style joints MeshBody drives
// (sim/mesh_body.hpp), fits the outfit, shoes, hair and eyebrows by their .mhclo (proxy vertices'
// skin weights interpolated from their base vertices), hides the body faces the outfit and shoes
// delete and the helper geometry, and gives every part its textured material (tinted). Skin and
// garment textures come from the .mhmat files; a missing texture is a warning and the part is
// drawn in a flat colour.
//
// Thread contract: readers are free functions without shared state; a MakeHumanPack is
// immutable after construction and build() is safe from several threads at once;
// MakeHumanBodyCache is thread-safe.

#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include <ego3dpose/sim/body.hpp>
#include <ego3dpose/sim/gltf.hpp>
#include <ego3dpose/sim/mesh_body.hpp>
#include <ego3dpose/sim/texture.hpp>

namespace ego3dpose::sim {

// A MakeHuman asset file that cannot be read; the message names the file and the line.
class AssetError : public MeshError {
 public:
  using MeshError::MeshError;
};

// ---- Readers (MakeHuman's units and axes) ----

struct ObjMesh {
  std::string source;
  std::vector<Eigen::Vector3f> positions;
  std::vector<Eigen::Vector2f> uvs;  // v up
  std::vector<std::string> groups;   // `g` names, in order of first use ("" before any)
  // Polygons fanned from their first corner into triangles.
  std::vector<std::array<uint32_t, 3>> triangles;
  std::vector<std::array<int32_t, 3>> triangle_uvs;  // into uvs; −1 where a corner has none
  std::vector<uint32_t> triangle_face;               // the polygon (0-based) it came from
  std::vector<uint16_t> triangle_group;              // into groups
  size_t face_count = 0;

  int group_index(const std::string& name) const;  // −1 when absent
};
ObjMesh read_obj(const std::string& path);

struct MorphTarget {
  std::string source;
  std::vector<uint32_t> vertices;
  std::vector<Eigen::Vector3f> offsets;  // parallel to vertices
};
// A .target file, or a gzipped one (.target.gz; a truncated stream is an error too).
MorphTarget read_target(const std::string& path);

struct MhSkeleton {
  struct Bone {
    std::string name, parent;  // parent "" for a root
    std::string head, tail;    // joint names
  };
  std::string source;
  std::vector<Bone> bones;
  std::map<std::string, std::vector<uint32_t>> joints;

  int bone_index(const std::string& name) const;  // −1 when absent
};
MhSkeleton read_mhskel(const std::string& path);

struct MhWeights {
  std::string source;
  std::map<std::string, std::vector<std::pair<uint32_t, float>>> bones;
};
MhWeights read_mhw(const std::string& path);

struct MhProxy {
  struct ScaleRef {
    uint32_t a = 0, b = 0;   // base vertices whose distance along the axis sets the scale
    float reference = 0.0f;  // that distance when the proxy was made; 0: no scale given
  };
  struct Ref {
    std::array<uint32_t, 3> vertices{};
    std::array<float, 3> weights{};
    Eigen::Vector3f offset = Eigen::Vector3f::Zero();
  };
  std::string source;
  std::string name;
  std::string obj_file, material;  // as written: relative to the .mhclo's folder
  std::vector<std::string> tags;   // lower case
  std::array<ScaleRef, 3> scale;   // x, y, z
  std::vector<Ref> refs;           // one per proxy OBJ vertex
  std::vector<uint32_t> delete_vertices;

  bool has_tag(const std::string& tag) const;
  // The proxy's vertices on a (morphed) base mesh, same units and axes.
  std::vector<Eigen::Vector3f> fit(const std::vector<Eigen::Vector3f>& base) const;
};
MhProxy read_mhclo(const std::string& path);

struct MhMaterial {
  std::string source;
  std::string name;
  Eigen::Vector3f diffuse_colour{1.0f, 1.0f, 1.0f};
  std::string diffuse_texture;  // resolved against the .mhmat's folder; "" for none
  bool transparent = false;
  bool backface_cull = true;
};
MhMaterial read_mhmat(const std::string& path);

// A material's look for the renderer: its diffuse texture (shrunk to `max_texture_size`), tinted
// by the hue of its diffuse colour (its brightness is for MakeHuman's own shader); a missing or
// unreadable texture is a warning naming the file, and the part is drawn in `fallback` times that
// colour. Alpha-tested where the material is transparent and its texture has an alpha channel.
SurfaceMaterial surface_material(const MhMaterial& material, const std::string& name,
                                 int max_texture_size, const Eigen::Vector3f& fallback);

// The macro variables modeling_modifiers.json's macrodetails groups define ("Gender", "Age",
// "African", ..., "BodyProportions").
std::vector<std::string> read_macro_variables(const std::string& path);

// ---- Macro modifiers ----

struct MacroSliders {
  double gender = 0.5;  // 0 female .. 1 male
  double age = 0.5;     // 0.5 = 25 years .. 1 = 90 years (adults only)
  double muscle = 0.5;
  double weight = 0.5;
  double height = 0.5;
  double proportions = 0.5;                                   // 0 uncommon .. 1 ideal
  std::array<double, 3> ethnic{{1.0 / 3, 1.0 / 3, 1.0 / 3}};  // african, asian, caucasian
};

// The macro group of a target file's stem ("universal-female-young-averagemuscle-maxweight"):
// "universal", "ethnic", "height" or "proportions". Throws std::invalid_argument for a stem that
// is no macro target (an unknown word, or words of no group).
std::string macro_target_group(const std::string& stem);
// Its weight for `sliders`: the product of its words' factors (see above). Throws
// std::invalid_argument like macro_target_group, and for an age below 0.5.
double macro_target_weight(const std::string& stem, const MacroSliders& sliders);

// ---- Bodies ----

// What one subject looks like: shape sliders, height, and what it wears, each tinted.
struct MakeHumanLook {
  MacroSliders sliders;
  double height_m = 1.75;  // standing height the body is matched to
  int skin = 0;            // into MakeHumanPack::skins()
  Eigen::Vector3f skin_tint{1.0f, 1.0f, 1.0f};
  int outfit = -1;  // into garments(); −1: none
  Eigen::Vector3f outfit_tint{1.0f, 1.0f, 1.0f};
  int shoes = -1;
  Eigen::Vector3f shoes_tint{1.0f, 1.0f, 1.0f};
  int hair = -1;
  Eigen::Vector3f hair_colour{0.2f, 0.13f, 0.08f};
  int eyebrows = -1;
};

// A built body: posed by MeshBody (sim frame, metres) and drawn with its surface.
struct MakeHumanBody {
  MeshBody body;
  MeshSurface surface;
  double height_m = 0.0;  // its standing height (soles to crown), rest pose
};

struct MakeHumanOptions {
  int max_texture_size = 1024;  // textures are shrunk to this (longer side), then mip-mapped
};

class MakeHumanPack {
 public:
  enum class GarmentKind { kOutfit, kShoes, kHair, kEyebrows };
  struct Skin {
    std::string name;  // the .mhmat's, or "<name>+dark" for the tinted dark-skinned variant
    bool female = false;
    SurfaceMaterial material;
  };
  struct Garment {
    std::string name;
    GarmentKind kind = GarmentKind::kOutfit;
    bool female = false, male = false;  // from its tags (both when untagged)
    MhProxy proxy;
    ObjMesh mesh;
    SurfaceMaterial material;
  };

  // Reads the pack under `root` (the folder MANIFEST.md describes: makehuman/ and
  // makehuman-assets/ below it). Throws AssetError for a file that cannot be read, MeshError when
  // a needed file or bone is missing.
  explicit MakeHumanPack(const std::string& root, const MakeHumanOptions& options = {});

  const std::vector<Skin>& skins() const { return skins_; }
  const std::vector<Garment>& garments() const { return garments_; }
  const ObjMesh& base_mesh() const { return base_; }
  size_t target_count() const { return targets_.size(); }

  // The look of a subject: drawn from (seed, subject id) with the subject's height, and its
  // thickness as the weight slider. The same arguments give the same look.
  MakeHumanLook random_look(const Subject& subject, uint64_t seed) const;
  // The morphed base mesh (all vertices, helpers too), MakeHuman's units and axes.
  std::vector<Eigen::Vector3f> morph(const MacroSliders& sliders) const;
  MakeHumanBody build(const MakeHumanLook& look) const;

 private:
  struct Target {
    std::string stem;
    std::string group;
    MorphTarget morph;
  };
  void add_to(std::vector<Eigen::Vector3f>& positions, const MacroSliders& sliders,
              bool height_targets, double scale) const;
  double standing_height(const std::vector<Eigen::Vector3f>& positions) const;  // file units

  std::string root_;
  ObjMesh base_;
  MhSkeleton skeleton_;
  std::vector<Target> targets_;
  static constexpr int kJoints = 20;     // the UE-style joints MeshBody drives
  std::vector<uint8_t> is_skin_vertex_;  // in the base mesh's body group
  // Per base vertex: its .mhw weights summed per joint, normalised.
  std::vector<std::array<float, kJoints>> joint_weights_;
  std::array<int, kJoints> joint_bone_{};  // the bone whose head each joint sits at; −1: spine
  std::vector<Skin> skins_;
  std::vector<Garment> garments_;
};

// Built bodies by subject id, built once on first use (from `seed` and the subject) and kept, at
// most `capacity` of them (the oldest built goes first).
class MakeHumanBodyCache {
 public:
  MakeHumanBodyCache(std::shared_ptr<const MakeHumanPack> pack, uint64_t seed,
                     size_t capacity = 128);
  std::shared_ptr<const MakeHumanBody> get(const Subject& subject) const;
  const MakeHumanPack& pack() const { return *pack_; }

 private:
  struct Entry;
  std::shared_ptr<const MakeHumanPack> pack_;
  uint64_t seed_;
  size_t capacity_;
  mutable std::mutex mutex_;
  mutable std::map<std::string, std::shared_ptr<Entry>> entries_;
  mutable std::vector<std::string> order_;  // ids, oldest first
};

}  // namespace ego3dpose::sim
