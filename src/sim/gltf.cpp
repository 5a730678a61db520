// GCC 12 reports -Wnull-dereference false positives inside inlined nlohmann::json.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wnull-dereference"
#include <algorithm>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <type_traits>

#include <Eigen/Geometry>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <ego3dpose/sim/gltf.hpp>

namespace ego3dpose::sim {
namespace {

using Json = nlohmann::json;

constexpr uint32_t kMagic = 0x46546C67;      // "glTF"
constexpr uint32_t kChunkJson = 0x4E4F534A;  // "JSON"
constexpr uint32_t kChunkBin = 0x004E4942;   // "BIN\0"

uint32_t read_u32(const std::vector<char>& bytes, size_t offset) {
  uint32_t v = 0;
  std::memcpy(&v, bytes.data() + offset, sizeof v);
  return v;
}

// One accessor component; normalized integers map to [0, 1] or [−1, 1] as glTF defines.
template <typename T>
double component(const char* p, bool normalized) {
  T x;
  std::memcpy(&x, p, sizeof x);
  if constexpr (std::is_floating_point_v<T>) {
    return static_cast<double>(x);
  } else {
    if (!normalized) return static_cast<double>(x);
    return std::max(static_cast<double>(x) / std::numeric_limits<T>::max(), -1.0);
  }
}

// glTF (y up, the asset facing +z, +x its left) to the sim world (z up, x forward, y left).
Eigen::Vector3d to_sim(const Eigen::Vector3d& g) {
  return {g.z(), g.x(), g.y()};
}

class Reader {
 public:
  Reader(std::string path, Json json, std::vector<char> bin)
      : path_(std::move(path)), json_(std::move(json)), bin_(std::move(bin)) {}

  [[noreturn]] void fail(const std::string& what) const { throw MeshError(path_ + ": " + what); }

  const Json& json() const { return json_; }

  const Json& at(const Json& parent, const char* key, const std::string& where) const {
    if (!parent.is_object() || !parent.contains(key)) fail(where + " has no '" + key + "'");
    return parent.at(key);
  }

  const Json& element(const char* array, size_t index) const {
    if (!json_.contains(array) || !json_[array].is_array() || index >= json_[array].size()) {
      fail(fmt::format("refers to {}[{}], which does not exist", array, index));
    }
    return json_[array][index];
  }

  size_t index(const Json& value, const std::string& what) const {
    if (!value.is_number_integer() || value.get<int64_t>() < 0) {
      fail(what + " is not a non-negative integer");
    }
    return value.get<size_t>();
  }

  // An accessor's elements as doubles, `components` per element.
  std::vector<double> accessor(size_t index_value, int components) const {
    const std::string where = fmt::format("accessors[{}]", index_value);
    const Json& a = element("accessors", index_value);
    if (a.contains("sparse")) fail(where + " is sparse, which is not supported");
    static const std::pair<const char*, int> kTypes[] = {
        {"SCALAR", 1}, {"VEC2", 2}, {"VEC3", 3}, {"VEC4", 4}, {"MAT4", 16}};
    const std::string type = at(a, "type", where).get<std::string>();
    int type_components = 0;
    for (const auto& [name, n] : kTypes) {
      if (type == name) type_components = n;
    }
    if (type_components != components) {
      fail(fmt::format("{} is {}; expected {} components", where, type, components));
    }
    const int component_type = at(a, "componentType", where).get<int>();
    size_t component_size = 0;
    switch (component_type) {
      case 5120:
      case 5121:
        component_size = 1;
        break;
      case 5122:
      case 5123:
        component_size = 2;
        break;
      case 5125:
      case 5126:
        component_size = 4;
        break;
      default:
        fail(fmt::format("{} has componentType {}", where, component_type));
    }
    const size_t count = index(at(a, "count", where), where + ".count");
    const bool normalized = a.value("normalized", false);
    const size_t view_index = index(at(a, "bufferView", where), where + ".bufferView");
    const Json& view = element("bufferViews", view_index);
    const std::string view_where = fmt::format("bufferViews[{}]", view_index);
    if (index(at(view, "buffer", view_where), view_where + ".buffer") != 0) {
      fail(view_where + " is in an external buffer; only the file's own BIN chunk is read");
    }
    const size_t element_size = component_size * static_cast<size_t>(components);
    const size_t stride = view.value("byteStride", element_size);
    const size_t start = view.value("byteOffset", size_t{0}) + a.value("byteOffset", size_t{0});
    const size_t view_end =
        view.value("byteOffset", size_t{0}) + index(at(view, "byteLength", view_where), view_where);
    if (count > 0 && (stride < element_size || view_end > bin_.size() ||
                      start + (count - 1) * stride + element_size > view_end)) {
      fail(where + " reaches beyond its buffer view or the BIN chunk");
    }
    std::vector<double> out(count * static_cast<size_t>(components));
    for (size_t i = 0; i < count; ++i) {
      for (int c = 0; c < components; ++c) {
        const char* p = bin_.data() + start + i * stride + static_cast<size_t>(c) * component_size;
        double v = 0.0;
        switch (component_type) {
          case 5120:
            v = component<int8_t>(p, normalized);
            break;
          case 5121:
            v = component<uint8_t>(p, normalized);
            break;
          case 5122:
            v = component<int16_t>(p, normalized);
            break;
          case 5123:
            v = component<uint16_t>(p, normalized);
            break;
          case 5125:
            v = component<uint32_t>(p, normalized);
            break;
          default:
            v = component<float>(p, normalized);
            break;
        }
        if (!std::isfinite(v)) fail(where + " holds a value that is not a finite number");
        out[i * static_cast<size_t>(components) + static_cast<size_t>(c)] = v;
      }
    }
    return out;
  }

  Eigen::Matrix4d local_transform(const Json& node) const {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    if (node.contains("matrix")) {
      const auto& v = node["matrix"];
      if (!v.is_array() || v.size() != 16) fail("a node's matrix does not have 16 numbers");
      for (int c = 0; c < 4; ++c) {
        for (int r = 0; r < 4; ++r)
          m(r, c) = v[static_cast<size_t>(c * 4 + r)].get<double>();
      }
      return m;
    }
    Eigen::Vector3d t = Eigen::Vector3d::Zero(), s = Eigen::Vector3d::Ones();
    Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
    if (node.contains("translation")) {
      for (int i = 0; i < 3; ++i)
        t[i] = node["translation"].at(static_cast<size_t>(i)).get<double>();
    }
    if (node.contains("rotation")) {
      const auto& r = node["rotation"];
      q = Eigen::Quaterniond(r.at(3).get<double>(), r.at(0).get<double>(), r.at(1).get<double>(),
                             r.at(2).get<double>())
              .normalized();
    }
    if (node.contains("scale")) {
      for (int i = 0; i < 3; ++i)
        s[i] = node["scale"].at(static_cast<size_t>(i)).get<double>();
    }
    m.topLeftCorner<3, 3>() = q.toRotationMatrix() * s.asDiagonal();
    m.topRightCorner<3, 1>() = t;
    return m;
  }

 private:
  std::string path_;
  Json json_;
  std::vector<char> bin_;
};

Reader open_glb(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw MeshError(path + ": cannot open the file");
  std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (bytes.size() < 20 || read_u32(bytes, 0) != kMagic) {
    throw MeshError(path + ": not a binary glTF file (no 'glTF' header)");
  }
  if (read_u32(bytes, 4) != 2) {
    throw MeshError(fmt::format("{}: glTF version {}; only 2 is read", path, read_u32(bytes, 4)));
  }
  Json json;
  std::vector<char> bin;
  bool have_json = false;
  for (size_t offset = 12; offset + 8 <= bytes.size();) {
    const size_t length = read_u32(bytes, offset);
    const uint32_t type = read_u32(bytes, offset + 4);
    if (offset + 8 + length > bytes.size())
      throw MeshError(path + ": a chunk runs past the file's end");
    const char* data = bytes.data() + offset + 8;
    if (type == kChunkJson) {
      try {
        json = Json::parse(data, data + length);
      } catch (const Json::exception& e) {
        throw MeshError(path + ": its JSON chunk does not parse: " + e.what());
      }
      have_json = true;
    } else if (type == kChunkBin) {
      bin.assign(data, data + length);
    }
    offset += 8 + ((length + 3) & ~size_t{3});
  }
  if (!have_json) throw MeshError(path + ": no JSON chunk");
  return Reader(path, std::move(json), std::move(bin));
}

}  // namespace

int SkinnedMesh::joint_index(const std::string& name) const {
  const auto it = std::find(joint_names.begin(), joint_names.end(), name);
  return it == joint_names.end() ? -1 : static_cast<int>(it - joint_names.begin());
}

SkinnedMesh load_glb(const std::string& path) {
  const Reader reader = open_glb(path);
  const Json& j = reader.json();
  try {
    if (j.contains("extensionsRequired") && !j["extensionsRequired"].empty()) {
      reader.fail("requires extensions (" + j["extensionsRequired"].dump() +
                  "); none are supported");
    }
    const Json& nodes = reader.at(j, "nodes", "the file");
    const size_t node_count = nodes.size();
    std::vector<int> parent(node_count, -1);
    for (size_t n = 0; n < node_count; ++n) {
      for (const auto& c : nodes[n].value("children", Json::array())) {
        const size_t child = reader.index(c, fmt::format("nodes[{}].children", n));
        if (child >= node_count || parent[child] >= 0) {
          reader.fail(fmt::format("nodes[{}] has a bad or second parent", child));
        }
        parent[child] = static_cast<int>(n);
      }
    }
    // Global transforms (the node graph is a forest; depth bounded by the node count).
    std::vector<Eigen::Matrix4d> global(node_count);
    for (size_t n = 0; n < node_count; ++n) {
      Eigen::Matrix4d m = reader.local_transform(nodes[n]);
      size_t steps = 0;
      for (int p = parent[n]; p >= 0; p = parent[static_cast<size_t>(p)]) {
        if (++steps > node_count) reader.fail("the node hierarchy has a cycle");
        m = reader.local_transform(nodes[static_cast<size_t>(p)]) * m;
      }
      global[n] = m;
    }

    size_t mesh_node = node_count;
    for (size_t n = 0; n < node_count; ++n) {
      if (nodes[n].contains("mesh") && nodes[n].contains("skin")) {
        mesh_node = n;
        break;
      }
    }
    if (mesh_node == node_count) reader.fail("no node has both a mesh and a skin");
    const Json& skin =
        reader.element("skins", reader.index(nodes[mesh_node]["skin"], "the mesh node's skin"));
    const Json& joint_nodes = reader.at(skin, "joints", "the skin");
    SkinnedMesh out;
    out.source = path;
    std::vector<Eigen::Matrix4d> skinning;  // joint's global × inverse bind: rest pose
    const std::vector<double> inverse_bind =
        skin.contains("inverseBindMatrices")
            ? reader.accessor(reader.index(skin["inverseBindMatrices"], "inverseBindMatrices"), 16)
            : std::vector<double>(16 * joint_nodes.size(), 0.0);
    if (inverse_bind.size() != 16 * joint_nodes.size()) {
      reader.fail("the skin's inverseBindMatrices do not match its joint count");
    }
    std::vector<int> node_to_joint(node_count, -1);
    for (size_t k = 0; k < joint_nodes.size(); ++k) {
      const size_t n = reader.index(joint_nodes[k], "skin.joints");
      if (n >= node_count) reader.fail("the skin names a node that does not exist");
      node_to_joint[n] = static_cast<int>(k);
      Eigen::Matrix4d ibm = Eigen::Matrix4d::Identity();
      if (skin.contains("inverseBindMatrices")) {
        for (int c = 0; c < 4; ++c) {
          for (int r = 0; r < 4; ++r)
            ibm(r, c) = inverse_bind[16 * k + static_cast<size_t>(c * 4 + r)];
        }
      }
      skinning.push_back(global[n] * ibm);
      out.joint_names.push_back(nodes[n].value("name", fmt::format("node{}", n)));
      out.joint_rest_positions.push_back(to_sim(global[n].topRightCorner<3, 1>()));
    }
    for (size_t k = 0; k < joint_nodes.size(); ++k) {
      int p = parent[joint_nodes[k].get<size_t>()];
      while (p >= 0 && node_to_joint[static_cast<size_t>(p)] < 0)
        p = parent[static_cast<size_t>(p)];
      out.joint_parents.push_back(p < 0 ? -1 : node_to_joint[static_cast<size_t>(p)]);
    }

    const Json& mesh =
        reader.element("meshes", reader.index(nodes[mesh_node]["mesh"], "the node's mesh"));
    const Json& primitives = reader.at(mesh, "primitives", "the mesh");
    for (size_t pi = 0; pi < primitives.size(); ++pi) {
      const Json& prim = primitives[pi];
      const std::string where = fmt::format("mesh primitive {}", pi);
      if (prim.value("mode", 4) != 4) reader.fail(where + " is not a triangle list");
      const Json& attributes = reader.at(prim, "attributes", where);
      for (const char* key : {"POSITION", "JOINTS_0", "WEIGHTS_0"})
        reader.at(attributes, key, where);
      const auto pos = reader.accessor(reader.index(attributes["POSITION"], "POSITION"), 3);
      const size_t vertices = pos.size() / 3;
      const auto nrm = attributes.contains("NORMAL")
                           ? reader.accessor(reader.index(attributes["NORMAL"], "NORMAL"), 3)
                           : std::vector<double>(pos.size(), 0.0);
      const auto jnt = reader.accessor(reader.index(attributes["JOINTS_0"], "JOINTS_0"), 4);
      const auto wgt = reader.accessor(reader.index(attributes["WEIGHTS_0"], "WEIGHTS_0"), 4);
      if (nrm.size() != pos.size() || jnt.size() != 4 * vertices || wgt.size() != 4 * vertices) {
        reader.fail(where + ": its attributes have different vertex counts");
      }
      const auto base = static_cast<uint32_t>(out.positions.size());
      for (size_t v = 0; v < vertices; ++v) {
        std::array<uint16_t, 4> joints{};
        std::array<float, 4> weights{};
        double sum = 0.0;
        Eigen::Matrix4d blend = Eigen::Matrix4d::Zero();
        for (size_t k = 0; k < 4; ++k) {
          const double joint = jnt[4 * v + k];
          if (joint < 0 || joint >= static_cast<double>(joint_nodes.size())) {
            reader.fail(fmt::format("{}: vertex {} names skin joint {}", where, v, joint));
          }
          joints[k] = static_cast<uint16_t>(joint);
          sum += wgt[4 * v + k];
          blend += wgt[4 * v + k] * skinning[joints[k]];
        }
        if (!(sum > 1e-6)) reader.fail(fmt::format("{}: vertex {} has no skin weight", where, v));
        for (size_t k = 0; k < 4; ++k)
          weights[k] = static_cast<float>(wgt[4 * v + k] / sum);
        blend /= sum;
        const Eigen::Vector4d p(pos[3 * v], pos[3 * v + 1], pos[3 * v + 2], 1.0);
        const Eigen::Vector3d n(nrm[3 * v], nrm[3 * v + 1], nrm[3 * v + 2]);
        out.positions.push_back(to_sim((blend * p).head<3>()).cast<float>());
        const Eigen::Vector3d rest_normal = to_sim(blend.topLeftCorner<3, 3>() * n);
        out.normals.push_back(rest_normal.normalized().cast<float>());
        out.skin_joints.push_back(joints);
        out.skin_weights.push_back(weights);
      }
      std::vector<double> indices;
      if (prim.contains("indices")) {
        indices = reader.accessor(reader.index(prim["indices"], "indices"), 1);
      } else {
        for (size_t v = 0; v < vertices; ++v)
          indices.push_back(static_cast<double>(v));
      }
      if (indices.size() % 3 != 0) reader.fail(where + ": its index count is not a multiple of 3");
      for (size_t t = 0; t < indices.size(); t += 3) {
        std::array<uint32_t, 3> tri{};
        for (size_t k = 0; k < 3; ++k) {
          if (indices[t + k] >= static_cast<double>(vertices)) {
            reader.fail(fmt::format("{}: index {} beyond its {} vertices", where, indices[t + k],
                                    vertices));
          }
          tri[k] = base + static_cast<uint32_t>(indices[t + k]);
        }
        out.triangles.push_back(tri);
        out.triangle_primitive.push_back(static_cast<uint8_t>(std::min<size_t>(pi, 255)));
      }
    }
    if (out.triangles.empty()) reader.fail("the skinned mesh has no triangles");
    return out;
  } catch (const Json::exception& e) {
    reader.fail(std::string("unexpected JSON: ") + e.what());
  }
}

}  // namespace ego3dpose::sim

#pragma GCC diagnostic pop
