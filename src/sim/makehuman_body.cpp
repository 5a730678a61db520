// MakeHuman bodies (include/ego3dpose/sim/makehuman.hpp): the pack, the per-subject look, the
// body built from it, and the per-subject cache.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <future>
#include <limits>
#include <random>

#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/sim/makehuman.hpp>

#include "stable_hash.hpp"

namespace ego3dpose::sim {
namespace {

namespace fs = std::filesystem;

// The UE-style joints MeshBody drives (the names its segments know), and the MakeHuman bone
// whose head each sits at. The chest (spine_03) has no bone of its own at our skeleton's chest
// height: it sits on the line from pelvis to neck at our bone lengths' ratio (kChestFraction).
struct JointSpec {
  const char* name;
  int parent;
  const char* bone;  // "" for the chest
};
enum : int {
  kJPelvis,
  kJSpine,
  kJClavicleL,
  kJClavicleR,
  kJNeck,
  kJHead,
  kJUpperarmL,
  kJUpperarmR,
  kJLowerarmL,
  kJLowerarmR,
  kJHandL,
  kJHandR,
  kJThighL,
  kJThighR,
  kJCalfL,
  kJCalfR,
  kJFootL,
  kJFootR,
  kJBallL,
  kJBallR,
  kJCount
};
constexpr std::array<JointSpec, kJCount> kJointSpecs{{
    {"pelvis", -1, "spine05"},
    {"spine_03", kJPelvis, ""},
    {"clavicle_l", kJSpine, "clavicle.L"},
    {"clavicle_r", kJSpine, "clavicle.R"},
    {"neck_01", kJSpine, "neck01"},
    {"head", kJNeck, "head"},
    {"upperarm_l", kJClavicleL, "upperarm01.L"},
    {"upperarm_r", kJClavicleR, "upperarm01.R"},
    {"lowerarm_l", kJUpperarmL, "lowerarm01.L"},
    {"lowerarm_r", kJUpperarmR, "lowerarm01.R"},
    {"hand_l", kJLowerarmL, "wrist.L"},
    {"hand_r", kJLowerarmR, "wrist.R"},
    {"thigh_l", kJPelvis, "upperleg01.L"},
    {"thigh_r", kJPelvis, "upperleg01.R"},
    {"calf_l", kJThighL, "lowerleg01.L"},
    {"calf_r", kJThighR, "lowerleg01.R"},
    {"foot_l", kJCalfL, "foot.L"},
    {"foot_r", kJCalfR, "foot.R"},
    {"ball_l", kJFootL, "toe3-1.L"},
    {"ball_r", kJFootR, "toe3-1.R"},
}};
// Pelvis → chest over pelvis → neck in default_bone_lengths (0.27 of 0.27 + 0.30).
constexpr double kChestFraction = 0.27 / 0.57;

// MakeHuman bones whose skin moves with a joint; any other bone moves with its nearest listed
// ancestor (fingers with the wrist, the face with the head, breasts with the chest), toes with
// the ball. Left side; the right side is the same with ".R" / "_r".
struct BoneJoint {
  const char* bone;
  int joint;
};
constexpr std::array<BoneJoint, 23> kBoneJoints{{
    {"root", kJPelvis},
    {"spine05", kJPelvis},
    {"spine04", kJPelvis},
    {"spine03", kJPelvis},
    {"spine02", kJSpine},
    {"spine01", kJSpine},
    {"neck01", kJNeck},
    {"neck02", kJNeck},
    {"neck03", kJNeck},
    {"head", kJHead},
    {"pelvis.L", kJPelvis},
    {"clavicle.L", kJClavicleL},
    {"shoulder01.L", kJClavicleL},
    {"upperarm01.L", kJUpperarmL},
    {"upperarm02.L", kJUpperarmL},
    {"lowerarm01.L", kJLowerarmL},
    {"lowerarm02.L", kJLowerarmL},
    {"wrist.L", kJHandL},
    {"upperleg01.L", kJThighL},
    {"upperleg02.L", kJThighL},
    {"lowerleg01.L", kJCalfL},
    {"lowerleg02.L", kJCalfL},
    {"foot.L", kJFootL},
}};

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// Left joints are followed by their right partner in the enum.
int mirrored_joint(int joint) {
  switch (joint) {
    case kJClavicleL:
    case kJUpperarmL:
    case kJLowerarmL:
    case kJHandL:
    case kJThighL:
    case kJCalfL:
    case kJFootL:
    case kJBallL:
      return joint + 1;
    default:
      return joint;
  }
}

// The joint a bone's own name assigns, or −1.
int listed_joint(const std::string& bone) {
  const bool right = ends_with(bone, ".R");
  const std::string left = right ? bone.substr(0, bone.size() - 2) + ".L" : bone;
  for (const BoneJoint& b : kBoneJoints) {
    if (left == b.bone) return right ? mirrored_joint(b.joint) : b.joint;
  }
  if (bone.rfind("toe", 0) == 0) {
    if (ends_with(bone, ".L")) return kJBallL;
    if (ends_with(bone, ".R")) return kJBallR;
  }
  return -1;
}

int joint_of_bone(const MhSkeleton& skeleton, const std::string& bone) {
  std::string b = bone;
  for (size_t guard = 0; guard <= skeleton.bones.size() && !b.empty(); ++guard) {
    const int j = listed_joint(b);
    if (j >= 0) return j;
    const int index = skeleton.bone_index(b);
    if (index < 0) return kJPelvis;
    b = skeleton.bones[static_cast<size_t>(index)].parent;
  }
  return kJPelvis;  // a root that is none of ours
}

// MakeHuman's frame (decimetres, y up, facing +z, left +x) to ours (metres, z up, x forward,
// y left): a cyclic permutation, a proper rotation.
Eigen::Vector3f to_sim(const Eigen::Vector3f& p) {
  return Eigen::Vector3f(0.1f * p.z(), 0.1f * p.x(), 0.1f * p.y());
}

std::vector<fs::path> sorted_entries(const fs::path& folder, bool directories) {
  std::vector<fs::path> out;
  if (!fs::is_directory(folder)) return out;
  for (const auto& e : fs::directory_iterator(folder)) {
    if (directories ? e.is_directory() : e.is_regular_file()) out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

SurfaceMaterial surface_material(const MhMaterial& m, const std::string& name, int max_size,
                                 const Eigen::Vector3f& fallback) {
  SurfaceMaterial s;
  s.name = name;
  // The diffuse colour's hue tints the texture; its brightness is for MakeHuman's own shader
  // (the dark-skinned male's 0.5 would darken a texture that is already dark).
  s.colour = m.diffuse_colour / std::max(1e-3f, m.diffuse_colour.maxCoeff());
  if (!m.diffuse_texture.empty()) {
    s.texture = load_texture(m.diffuse_texture, max_size);
    if (!s.texture) {
      log::get("sim")->warn("{}: diffuse texture '{}' is missing or unreadable; '{}' is drawn flat",
                            m.source, m.diffuse_texture, name);
    }
  }
  if (!s.texture) s.colour = s.colour.cwiseProduct(fallback);
  s.alpha_test = m.transparent && s.texture && s.texture->has_alpha();
  return s;
}

MakeHumanPack::MakeHumanPack(const std::string& root, const MakeHumanOptions& options)
    : root_(root) {
  static_assert(kJoints == kJCount);
  const fs::path data = fs::path(root) / "makehuman" / "makehuman" / "data";
  const fs::path assets = fs::path(root) / "makehuman-assets" / "base";
  if (!fs::is_directory(data)) {
    throw MeshError(root + ": not a MakeHuman pack (no makehuman/makehuman/data folder)");
  }
  auto logger = log::get("sim");
  base_ = read_obj((data / "3dobjs" / "base.obj").string());
  const size_t n = base_.positions.size();
  const int body_group = base_.group_index("body");
  if (body_group < 0) throw MeshError(base_.source + ": no 'body' group");
  is_skin_vertex_.assign(n, 0);
  for (size_t t = 0; t < base_.triangles.size(); ++t) {
    if (base_.triangle_group[t] != body_group) continue;
    for (uint32_t v : base_.triangles[t])
      is_skin_vertex_[v] = 1;
  }

  skeleton_ = read_mhskel((data / "rigs" / "default.mhskel").string());
  for (const auto& [name, vertices] : skeleton_.joints) {
    for (uint32_t v : vertices) {
      if (v >= n) {
        throw AssetError(skeleton_.source + ": joint '" + name + "' lists vertex " +
                         std::to_string(v) + ", beyond the base mesh's " + std::to_string(n));
      }
    }
  }
  for (int j = 0; j < kJCount; ++j) {
    const std::string bone = kJointSpecs[static_cast<size_t>(j)].bone;
    joint_bone_[static_cast<size_t>(j)] = bone.empty() ? -1 : skeleton_.bone_index(bone);
    if (!bone.empty() && joint_bone_[static_cast<size_t>(j)] < 0) {
      throw MeshError(skeleton_.source + ": no bone '" + bone + "', which our body's '" +
                      kJointSpecs[static_cast<size_t>(j)].name + "' joint needs");
    }
  }

  const MhWeights weights = read_mhw((data / "rigs" / "default_weights.mhw").string());
  joint_weights_.assign(n, {});
  for (const auto& [bone, list] : weights.bones) {
    if (skeleton_.bone_index(bone) < 0) {
      throw AssetError(weights.source + ": bone '" + bone + "' is not in " + skeleton_.source);
    }
    const auto j = static_cast<size_t>(joint_of_bone(skeleton_, bone));
    for (const auto& [v, w] : list) {
      if (v >= n) {
        throw AssetError(weights.source + ": bone '" + bone + "' weights vertex " +
                         std::to_string(v) + ", beyond the base mesh's " + std::to_string(n));
      }
      joint_weights_[v][j] += std::max(0.0f, w);
    }
  }
  for (auto& w : joint_weights_) {
    float sum = 0.0f;
    for (float x : w)
      sum += x;
    if (sum <= 0.0f) {
      w[kJPelvis] = 1.0f;
    } else {
      for (float& x : w)
        x /= sum;
    }
  }

  // The macro modifiers MakeHuman defines: each must be one the target weights model.
  const std::vector<std::string> macro_variables =
      read_macro_variables((data / "modifiers" / "modeling_modifiers.json").string());
  for (const std::string& v : macro_variables) {
    static const std::array<const char*, 9> kModelled{{"Gender", "Age", "African", "Asian",
                                                       "Caucasian", "Muscle", "Weight", "Height",
                                                       "BodyProportions"}};
    if (std::find_if(kModelled.begin(), kModelled.end(), [&](const char* m) { return v == m; }) ==
        kModelled.end()) {
      logger->warn("{}: macro modifier '{}' is not modelled; its targets get no weight",
                   (data / "modifiers" / "modeling_modifiers.json").string(), v);
    }
  }

  // Macro targets: every *.target(.gz) under targets/macrodetails and its subfolders.
  const fs::path macro = data / "targets" / "macrodetails";
  std::vector<fs::path> files;
  for (const fs::path& folder : {macro, macro / "height", macro / "proportions"}) {
    for (const fs::path& f : sorted_entries(folder, false))
      files.push_back(f);
  }
  for (const fs::path& f : files) {
    std::string stem = f.filename().string();
    for (const std::string suffix : {".gz", ".target"}) {
      if (ends_with(stem, suffix)) stem.resize(stem.size() - suffix.size());
    }
    if (!ends_with(f.filename().string(), ".target") &&
        !ends_with(f.filename().string(), ".target.gz")) {
      continue;
    }
    Target t;
    t.stem = stem;
    try {
      t.group = macro_target_group(stem);
    } catch (const std::invalid_argument& e) {
      logger->warn("{}: skipped ({})", f.string(), e.what());
      continue;
    }
    t.morph = read_target(f.string());
    for (uint32_t v : t.morph.vertices) {
      if (v >= n) {
        throw AssetError(t.morph.source + ": vertex " + std::to_string(v) +
                         " is beyond the base mesh's " + std::to_string(n));
      }
    }
    targets_.push_back(std::move(t));
  }
  if (targets_.empty()) throw MeshError(macro.string() + ": no macro targets");

  // Skins: every .mhmat under skins/; a dark-skinned female is made from a light one, tinted by
  // the ratio of the dark and light male textures' mean colours.
  const Eigen::Vector3f skin_grey(0.8f, 0.6f, 0.5f);
  for (const fs::path& folder : sorted_entries(assets / "skins", true)) {
    for (const fs::path& f : sorted_entries(folder, false)) {
      if (f.extension() != ".mhmat") continue;
      const MhMaterial m = read_mhmat(f.string());
      Skin s;
      s.name = f.stem().string();
      s.female = s.name.find("female") != std::string::npos;
      s.material = surface_material(m, s.name, options.max_texture_size, skin_grey);
      skins_.push_back(std::move(s));
    }
  }
  if (skins_.empty()) throw MeshError((assets / "skins").string() + ": no skin materials");
  const auto find_skin = [&](const char* a, bool female) -> const Skin* {
    for (const Skin& s : skins_) {
      if (s.female == female && s.name.find(a) != std::string::npos) return &s;
    }
    return nullptr;
  };
  const auto albedo_mean = [](const SurfaceMaterial& m) -> Eigen::Vector3f {
    return m.texture ? Eigen::Vector3f(m.texture->mean().head<3>().cwiseProduct(m.colour))
                     : m.colour;
  };
  const Skin* dark_male = find_skin("african", false);
  const Skin* light_male = find_skin("caucasian", false);
  const Skin* light_female = find_skin("caucasian", true);
  if (!find_skin("african", true) && dark_male && light_male && light_female) {
    const Eigen::Vector3f ratio =
        albedo_mean(dark_male->material)
            .cwiseQuotient(albedo_mean(light_male->material).cwiseMax(1e-3f));
    Skin dark = *light_female;
    dark.name += "+dark";
    dark.material.name = dark.name;
    dark.material.colour = dark.material.colour.cwiseProduct(ratio);
    skins_.push_back(std::move(dark));
  }

  // Garments: one .mhclo per folder of clothes/ (shoes by name or tag), hair/ and eyebrows/.
  const std::array<std::pair<const char*, GarmentKind>, 3> kinds{{
      {"clothes", GarmentKind::kOutfit},
      {"hair", GarmentKind::kHair},
      {"eyebrows", GarmentKind::kEyebrows},
  }};
  for (const auto& [sub, kind] : kinds) {
    for (const fs::path& folder : sorted_entries(assets / sub, true)) {
      for (const fs::path& f : sorted_entries(folder, false)) {
        if (f.extension() != ".mhclo") continue;
        Garment g;
        g.proxy = read_mhclo(f.string());
        g.name = g.proxy.name.empty() ? f.stem().string() : g.proxy.name;
        g.kind = kind;
        if (kind == GarmentKind::kOutfit &&
            (g.proxy.has_tag("shoes") || f.stem().string().rfind("shoes", 0) == 0)) {
          g.kind = GarmentKind::kShoes;
        }
        g.female = g.proxy.has_tag("female");
        g.male = g.proxy.has_tag("male");
        if (!g.female && !g.male) g.female = g.male = true;
        g.mesh = read_obj((folder / g.proxy.obj_file).string());
        if (g.mesh.positions.size() != g.proxy.refs.size()) {
          throw AssetError(g.proxy.source + ": " + std::to_string(g.proxy.refs.size()) +
                           " proxy vertices, but " + g.mesh.source + " has " +
                           std::to_string(g.mesh.positions.size()) + " (truncated?)");
        }
        for (const auto& r : g.proxy.refs) {
          for (uint32_t v : r.vertices) {
            if (v >= n) {
              throw AssetError(g.proxy.source + ": base vertex " + std::to_string(v) +
                               " is beyond the base mesh's " + std::to_string(n));
            }
          }
        }
        for (const auto& s : g.proxy.scale) {
          if (s.reference > 0.0f && (s.a >= n || s.b >= n)) {
            throw AssetError(g.proxy.source + ": a scale vertex is beyond the base mesh's " +
                             std::to_string(n));
          }
        }
        const Eigen::Vector3f flat = kind == GarmentKind::kHair || kind == GarmentKind::kEyebrows
                                         ? Eigen::Vector3f(0.15f, 0.1f, 0.07f)
                                         : Eigen::Vector3f(0.5f, 0.5f, 0.5f);
        MhMaterial m;
        if (!g.proxy.material.empty()) {
          m = read_mhmat((folder / g.proxy.material).lexically_normal().string());
        } else {
          m.source = g.proxy.source;
        }
        g.material = surface_material(m, g.name, options.max_texture_size, flat);
        if (kind == GarmentKind::kHair || kind == GarmentKind::kEyebrows) {
          g.material.tint_luminance = g.material.texture != nullptr;
        }
        garments_.push_back(std::move(g));
      }
    }
  }
  logger->info("MakeHuman pack {}: {} vertices, {} macro targets, {} skins, {} garments", root, n,
               targets_.size(), skins_.size(), garments_.size());
}

void MakeHumanPack::add_to(std::vector<Eigen::Vector3f>& positions, const MacroSliders& sliders,
                           bool height_targets, double scale) const {
  for (const Target& t : targets_) {
    if ((t.group == "height") != height_targets) continue;
    const auto w = static_cast<float>(scale * macro_target_weight(t.stem, sliders));
    if (std::abs(w) < 1e-6f) continue;
    for (size_t i = 0; i < t.morph.vertices.size(); ++i)
      positions[t.morph.vertices[i]] += w * t.morph.offsets[i];
  }
}

std::vector<Eigen::Vector3f> MakeHumanPack::morph(const MacroSliders& sliders) const {
  std::vector<Eigen::Vector3f> p = base_.positions;
  add_to(p, sliders, false, 1.0);
  add_to(p, sliders, true, 1.0);
  return p;
}

double MakeHumanPack::standing_height(const std::vector<Eigen::Vector3f>& positions) const {
  float lo = std::numeric_limits<float>::max(), hi = std::numeric_limits<float>::lowest();
  for (size_t v = 0; v < positions.size(); ++v) {
    if (!is_skin_vertex_[v]) continue;
    lo = std::min(lo, positions[v].y());
    hi = std::max(hi, positions[v].y());
  }
  return static_cast<double>(hi - lo);
}

MakeHumanBody MakeHumanPack::build(const MakeHumanLook& look) const {
  const size_t n = base_.positions.size();
  // The shape without its height targets, and those targets' full-slider displacements: the
  // mesh is linear in them, so the height slider is solved on the skin's extent alone.
  MacroSliders sliders = look.sliders;
  std::vector<Eigen::Vector3f> shape = base_.positions;
  add_to(shape, sliders, false, 1.0);
  std::vector<Eigen::Vector3f> taller(n, Eigen::Vector3f::Zero()), shorter = taller;
  sliders.height = 1.0;
  add_to(taller, sliders, true, 1.0);
  sliders.height = 0.0;
  add_to(shorter, sliders, true, 1.0);
  std::vector<Eigen::Vector3f> p(n);
  const auto at = [&](double h) {
    const auto up = static_cast<float>(std::max(0.0, 2 * h - 1));
    const auto down = static_cast<float>(std::max(0.0, 1 - 2 * h));
    for (size_t v = 0; v < n; ++v)
      p[v] = shape[v] + up * taller[v] + down * shorter[v];
    return 0.1 * standing_height(p);  // metres
  };
  const double target = look.height_m;
  double h = 0.5;
  if (at(0.0) >= target) {
    h = 0.0;
  } else if (at(1.0) <= target) {
    h = 1.0;
  } else {
    double lo = 0.0, hi = 1.0;
    for (int i = 0; i < 30; ++i) {
      h = 0.5 * (lo + hi);
      (at(h) < target ? lo : hi) = h;
    }
  }
  // What the slider's range cannot reach, a uniform scale does.
  const auto scale = static_cast<float>(target / at(h));
  for (auto& x : p)
    x *= scale;

  SkinnedMesh mesh;
  mesh.source = root_ + " (MakeHuman)";
  // Joints at their vertex groups' means.
  const auto joint_at = [&](const std::string& name) {
    Eigen::Vector3f sum = Eigen::Vector3f::Zero();
    const auto& vertices = skeleton_.joints.at(name);
    for (uint32_t v : vertices)
      sum += p[v];
    return to_sim(sum / static_cast<float>(vertices.size()));
  };
  mesh.joint_names.resize(kJCount);
  mesh.joint_parents.resize(kJCount);
  mesh.joint_rest_positions.resize(kJCount);
  for (int j = 0; j < kJCount; ++j) {
    const auto k = static_cast<size_t>(j);
    mesh.joint_names[k] = kJointSpecs[k].name;
    mesh.joint_parents[k] = kJointSpecs[k].parent;
    if (joint_bone_[k] >= 0) {
      mesh.joint_rest_positions[k] =
          joint_at(skeleton_.bones[static_cast<size_t>(joint_bone_[k])].head).cast<double>();
    }
  }
  mesh.joint_rest_positions[kJSpine] =
      mesh.joint_rest_positions[kJPelvis] +
      kChestFraction * (mesh.joint_rest_positions[kJNeck] - mesh.joint_rest_positions[kJPelvis]);

  const auto top4 = [](const std::array<float, kJoints>& w, std::array<uint16_t, 4>& joints,
                       std::array<float, 4>& weights) {
    std::array<int, kJoints> order;
    for (int j = 0; j < kJoints; ++j)
      order[static_cast<size_t>(j)] = j;
    std::partial_sort(order.begin(), order.begin() + 4, order.end(), [&](int a, int b) {
      return w[static_cast<size_t>(a)] > w[static_cast<size_t>(b)];
    });
    float sum = 0.0f;
    for (size_t i = 0; i < 4; ++i) {
      joints[i] = static_cast<uint16_t>(order[i]);
      weights[i] = std::max(0.0f, w[static_cast<size_t>(order[i])]);
      sum += weights[i];
    }
    if (sum <= 0.0f) {
      weights = {1.0f, 0.0f, 0.0f, 0.0f};
      joints[0] = kJPelvis;
    } else {
      for (float& x : weights)
        x /= sum;
    }
  };

  // Materials: skin, then each garment worn.
  MeshSurface surface;
  SurfaceMaterial skin = skins_.at(static_cast<size_t>(look.skin)).material;
  skin.colour = skin.colour.cwiseProduct(look.skin_tint);
  surface.materials.push_back(skin);
  struct Worn {
    const Garment* garment;
    Eigen::Vector3f tint;
    bool replaces_colour;
  };
  std::vector<Worn> worn;
  const auto wear = [&](int index, const Eigen::Vector3f& tint, bool replaces_colour) {
    if (index >= 0)
      worn.push_back({&garments_.at(static_cast<size_t>(index)), tint, replaces_colour});
  };
  wear(look.outfit, look.outfit_tint, false);
  wear(look.shoes, look.shoes_tint, false);
  wear(look.hair, look.hair_colour, true);
  wear(look.eyebrows, 0.7f * look.hair_colour, true);

  // Body faces under what is worn are hidden, and so are the helper and joint groups.
  std::vector<uint8_t> deleted(n, 0);
  for (const Worn& w : worn) {
    for (uint32_t v : w.garment->proxy.delete_vertices) {
      if (v < n) deleted[v] = 1;
    }
  }
  const int body_group = base_.group_index("body");
  std::vector<uint8_t> face_hidden(base_.face_count, 0);
  for (size_t t = 0; t < base_.triangles.size(); ++t) {
    for (uint32_t v : base_.triangles[t])
      face_hidden[base_.triangle_face[t]] |= deleted[v];
  }
  std::vector<int32_t> remap(n, -1);
  const auto uv_of = [](const ObjMesh& m, int32_t i) {
    return i >= 0 ? m.uvs[static_cast<size_t>(i)] : Eigen::Vector2f(0.0f, 0.0f);
  };
  for (size_t t = 0; t < base_.triangles.size(); ++t) {
    if (base_.triangle_group[t] != body_group || face_hidden[base_.triangle_face[t]]) continue;
    std::array<uint32_t, 3> tri;
    for (size_t c = 0; c < 3; ++c) {
      const uint32_t v = base_.triangles[t][c];
      if (remap[v] < 0) {
        remap[v] = static_cast<int32_t>(mesh.positions.size());
        mesh.positions.push_back(to_sim(p[v]));
        std::array<uint16_t, 4> joints;
        std::array<float, 4> weights;
        top4(joint_weights_[v], joints, weights);
        mesh.skin_joints.push_back(joints);
        mesh.skin_weights.push_back(weights);
      }
      tri[c] = static_cast<uint32_t>(remap[v]);
    }
    mesh.triangles.push_back(tri);
    mesh.triangle_primitive.push_back(0);
    surface.triangle_uvs.push_back({uv_of(base_, base_.triangle_uvs[t][0]),
                                    uv_of(base_, base_.triangle_uvs[t][1]),
                                    uv_of(base_, base_.triangle_uvs[t][2])});
    surface.triangle_material.push_back(0);
  }
  for (const Worn& w : worn) {
    const Garment& g = *w.garment;
    const auto material = static_cast<uint8_t>(surface.materials.size());
    SurfaceMaterial m = g.material;
    m.colour = w.replaces_colour && m.tint_luminance ? w.tint : m.colour.cwiseProduct(w.tint);
    m.layer = g.kind == GarmentKind::kShoes ? 1 : g.kind == GarmentKind::kOutfit ? 2 : 3;
    surface.materials.push_back(m);
    const auto first = static_cast<uint32_t>(mesh.positions.size());
    const std::vector<Eigen::Vector3f> fitted = g.proxy.fit(p);
    for (size_t v = 0; v < fitted.size(); ++v) {
      mesh.positions.push_back(to_sim(fitted[v]));
      // Skin weights from the base vertices it is bound to, in their proportions.
      std::array<float, kJoints> acc{};
      const auto& r = g.proxy.refs[v];
      for (size_t i = 0; i < 3; ++i) {
        for (size_t j = 0; j < static_cast<size_t>(kJoints); ++j)
          acc[j] += r.weights[i] * joint_weights_[r.vertices[i]][j];
      }
      std::array<uint16_t, 4> joints;
      std::array<float, 4> weights;
      top4(acc, joints, weights);
      mesh.skin_joints.push_back(joints);
      mesh.skin_weights.push_back(weights);
    }
    for (size_t t = 0; t < g.mesh.triangles.size(); ++t) {
      const auto& tri = g.mesh.triangles[t];
      mesh.triangles.push_back({first + tri[0], first + tri[1], first + tri[2]});
      mesh.triangle_primitive.push_back(material);
      surface.triangle_uvs.push_back({uv_of(g.mesh, g.mesh.triangle_uvs[t][0]),
                                      uv_of(g.mesh, g.mesh.triangle_uvs[t][1]),
                                      uv_of(g.mesh, g.mesh.triangle_uvs[t][2])});
      surface.triangle_material.push_back(material);
    }
  }
  // Smooth normals, area-weighted (MeshBody turns them with the skin).
  mesh.normals.assign(mesh.positions.size(), Eigen::Vector3f::Zero());
  for (const auto& tri : mesh.triangles) {
    const Eigen::Vector3f n3 = (mesh.positions[tri[1]] - mesh.positions[tri[0]])
                                   .cross(mesh.positions[tri[2]] - mesh.positions[tri[0]]);
    for (uint32_t v : tri)
      mesh.normals[v] += n3;
  }
  for (auto& nv : mesh.normals) {
    const float len = nv.norm();
    nv = len > 1e-12f ? Eigen::Vector3f(nv / len) : Eigen::Vector3f::UnitX();
  }
  surface.compute_uv_density(mesh.positions, mesh.triangles);
  return MakeHumanBody{MeshBody(std::move(mesh)), std::move(surface), target};
}

MakeHumanLook MakeHumanPack::random_look(const Subject& subject, uint64_t seed) const {
  std::mt19937_64 rng(mix(mix(seed, 0x6d616b6568756dULL), fnv1a(subject.id)));  // "makehum"
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const auto uf = [&](double lo, double hi) { return lo + (hi - lo) * u(rng); };
  const auto uff = [&](double lo, double hi) { return static_cast<float>(uf(lo, hi)); };
  const auto pick = [&](const std::vector<int>& options) {
    return options.empty() ? -1 : options[static_cast<size_t>(rng() % options.size())];
  };
  MakeHumanLook look;
  look.height_m = subject.height_m;
  const bool female = u(rng) < 0.5;
  MacroSliders& s = look.sliders;
  s.gender = female ? uf(0.0, 0.3) : uf(0.7, 1.0);
  s.age = uf(0.5, 0.875);  // 25 to about 70 years
  s.muscle = uf(0.25, 0.85);
  // The subject's thickness (0.8–1.25 by default) is its weight.
  s.weight = std::clamp(0.5 + 1.4 * (subject.thickness - 1.0) + uf(-0.05, 0.05), 0.1, 0.9);
  s.proportions = uf(0.3, 1.0);

  std::vector<int> skins;
  for (size_t i = 0; i < skins_.size(); ++i) {
    if (skins_[i].female == female) skins.push_back(static_cast<int>(i));
  }
  look.skin = skins.empty() ? 0 : pick(skins);
  const std::string& skin_name = skins_.at(static_cast<size_t>(look.skin)).name;
  // The ethnic mix leans towards the skin's.
  const size_t main =
      skin_name.find("african") != std::string::npos || skin_name.find("+dark") != std::string::npos
          ? 0
      : skin_name.find("asian") != std::string::npos ? 1
                                                     : 2;
  const double share = uf(0.6, 1.0), split = u(rng);
  for (size_t i = 0, k = 0; i < 3; ++i) {
    s.ethnic[i] = i == main ? share : (1.0 - share) * (k++ == 0 ? split : 1.0 - split);
  }
  const float brightness = uff(0.85, 1.1);
  look.skin_tint = brightness * Eigen::Vector3f(uff(0.95, 1.05), uff(0.95, 1.05), uff(0.95, 1.05));

  std::vector<int> outfits, shoes, hair_own, hair_other, eyebrows;
  for (size_t i = 0; i < garments_.size(); ++i) {
    const Garment& g = garments_[i];
    const bool fits = female ? g.female : g.male;
    const int k = static_cast<int>(i);
    switch (g.kind) {
      case GarmentKind::kOutfit:
        if (fits) outfits.push_back(k);
        break;
      case GarmentKind::kShoes:
        shoes.push_back(k);
        break;
      case GarmentKind::kHair:
        (fits ? hair_own : hair_other).push_back(k);
        break;
      case GarmentKind::kEyebrows:
        eyebrows.push_back(k);
        break;
    }
  }
  const auto cloth_tint = [&] {
    const float b = uff(0.7, 1.1);
    return Eigen::Vector3f(b * uff(0.8, 1.15), b * uff(0.8, 1.15), b * uff(0.8, 1.15));
  };
  look.outfit = pick(outfits);
  look.outfit_tint = cloth_tint();
  look.shoes = pick(shoes);
  look.shoes_tint = cloth_tint();
  // Hair mostly of the subject's kind; some men are bald.
  const double hair_draw = u(rng);
  if (female) {
    look.hair = hair_draw < 0.85 || hair_other.empty() ? pick(hair_own) : pick(hair_other);
  } else if (hair_draw < 0.8) {
    look.hair = pick(hair_own);
  } else if (hair_draw < 0.85) {
    look.hair = pick(hair_other);
  }
  static const std::array<Eigen::Vector3f, 6> kHairColours{{
      {0.05f, 0.04f, 0.035f},  // black
      {0.14f, 0.09f, 0.05f},   // dark brown
      {0.30f, 0.19f, 0.10f},   // brown
      {0.45f, 0.22f, 0.09f},   // auburn
      {0.72f, 0.58f, 0.36f},   // blond
      {0.62f, 0.61f, 0.60f},   // grey
  }};
  size_t colour = rng() % 5;
  if (s.age > 0.75 && u(rng) < 0.6) colour = 5;
  look.hair_colour = kHairColours[colour] * uff(0.85, 1.15);
  look.eyebrows = pick(eyebrows);
  return look;
}

struct MakeHumanBodyCache::Entry {
  std::shared_future<std::shared_ptr<const MakeHumanBody>> body;
};

MakeHumanBodyCache::MakeHumanBodyCache(std::shared_ptr<const MakeHumanPack> pack, uint64_t seed,
                                       size_t capacity)
    : pack_(std::move(pack)), seed_(seed), capacity_(std::max<size_t>(capacity, 1)) {}

std::shared_ptr<const MakeHumanBody> MakeHumanBodyCache::get(const Subject& subject) const {
  std::shared_ptr<Entry> entry;
  std::promise<std::shared_ptr<const MakeHumanBody>> promise;
  bool build = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = entries_.find(subject.id);
    if (it != entries_.end()) {
      entry = it->second;
    } else {
      entry = std::make_shared<Entry>();
      entry->body = promise.get_future().share();
      entries_[subject.id] = entry;
      order_.push_back(subject.id);
      if (order_.size() > capacity_) {
        entries_.erase(order_.front());  // its users keep their shared pointers
        order_.erase(order_.begin());
      }
      build = true;
    }
  }
  if (build) {
    // Built outside the lock: other subjects' bodies are not held up by this one.
    try {
      promise.set_value(
          std::make_shared<const MakeHumanBody>(pack_->build(pack_->random_look(subject, seed_))));
    } catch (...) {
      promise.set_exception(std::current_exception());
      std::lock_guard<std::mutex> lock(mutex_);
      entries_.erase(subject.id);
      order_.erase(std::remove(order_.begin(), order_.end(), subject.id), order_.end());
    }
  }
  return entry->body.get();
}

}  // namespace ego3dpose::sim
