// Readers for MakeHuman's file formats (include/ego3dpose/sim/makehuman.hpp), written from the
// formats as the pack's files show them, and its macro-target weights.
#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <stdexcept>
#include <string_view>

#include <nlohmann/json.hpp>
#include <zlib.h>

#include <ego3dpose/sim/makehuman.hpp>

namespace ego3dpose::sim {
namespace {

namespace fs = std::filesystem;

[[noreturn]] void fail(const std::string& path, size_t line, const std::string& problem) {
  throw AssetError(path + ":" + std::to_string(line) + ": " + problem);
}

// The whole file as text; a .gz file (or any gzip stream) is inflated, a plain one read as it is.
// A gzip stream that ends early is an error naming the line it ended on.
std::string read_text(const std::string& path) {
  if (!fs::is_regular_file(path)) throw AssetError(path + ": no such file");
  gzFile file = gzopen(path.c_str(), "rb");
  if (!file) throw AssetError(path + ": cannot open");
  std::string text;
  std::array<char, 1 << 16> buffer;
  while (true) {
    const int n = gzread(file, buffer.data(), static_cast<unsigned>(buffer.size()));
    if (n > 0) text.append(buffer.data(), static_cast<size_t>(n));
    if (n < static_cast<int>(buffer.size())) {
      int code = Z_OK;
      const char* message = gzerror(file, &code);
      if (n < 0 || (code != Z_OK && code != Z_STREAM_END)) {
        const std::string what = message ? message : "read error";
        gzclose(file);
        const size_t line = static_cast<size_t>(std::count(text.begin(), text.end(), '\n')) + 1;
        fail(path, line, "truncated or corrupt (" + what + ")");
      }
      if (gzeof(file) || n <= 0) break;
    }
  }
  gzclose(file);
  return text;
}

// Lines with their 1-based numbers; '\r' dropped.
template <typename F>
void for_each_line(const std::string& text, F&& f) {
  size_t start = 0, number = 1;
  while (start < text.size()) {
    size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    std::string_view line(text.data() + start, end - start);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    f(line, number);
    start = end + 1;
    ++number;
  }
}

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> out;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i])))
      ++i;
    const size_t start = i;
    while (i < line.size() && !std::isspace(static_cast<unsigned char>(line[i])))
      ++i;
    if (i > start) out.push_back(line.substr(start, i - start));
  }
  return out;
}

bool parse_float(std::string_view s, float& out) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto r = std::from_chars(s.data(), s.data() + s.size(), out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size() && std::isfinite(out);
}

template <typename Int>
bool parse_int(std::string_view s, Int& out) {
  const auto r = std::from_chars(s.data(), s.data() + s.size(), out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

bool starts_numeric(std::string_view s) {
  return !s.empty() && (std::isdigit(static_cast<unsigned char>(s.front())) || s.front() == '-' ||
                        s.front() == '.' || s.front() == '+');
}

std::string quoted(std::string_view s) {
  return "'" + std::string(s.substr(0, 40)) + (s.size() > 40 ? "...'" : "'");
}

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out)
    c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

// The rest of a line after its first word, trimmed (file names may hold spaces).
std::string rest_of(std::string_view line, std::string_view first) {
  std::string_view rest = line.substr(line.find(first) + first.size());
  while (!rest.empty() && std::isspace(static_cast<unsigned char>(rest.front())))
    rest.remove_prefix(1);
  while (!rest.empty() && std::isspace(static_cast<unsigned char>(rest.back())))
    rest.remove_suffix(1);
  return std::string(rest);
}

nlohmann::json read_json(const std::string& path) {
  const std::string text = read_text(path);
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    // The message says where: "parse error at line L, column C: ...".
    throw AssetError(path + ": " + e.what());
  }
}

}  // namespace

int ObjMesh::group_index(const std::string& name) const {
  const auto it = std::find(groups.begin(), groups.end(), name);
  return it == groups.end() ? -1 : static_cast<int>(it - groups.begin());
}

ObjMesh read_obj(const std::string& path) {
  ObjMesh mesh;
  mesh.source = path;
  const std::string text = read_text(path);
  int group = -1;
  std::vector<std::pair<uint32_t, int32_t>> corners;
  for_each_line(text, [&](std::string_view line, size_t number) {
    const auto words = split(line);
    if (words.empty() || words[0].front() == '#') return;
    const std::string_view key = words[0];
    if (key == "v" || key == "vt") {
      const size_t need = key == "v" ? 3 : 2;
      if (words.size() < need + 1) {
        fail(path, number, std::string(key) + " needs " + std::to_string(need) + " numbers");
      }
      std::array<float, 3> x{};
      for (size_t i = 0; i < need; ++i) {
        if (!parse_float(words[i + 1], x[i])) {
          fail(path, number, "not a number: " + quoted(words[i + 1]));
        }
      }
      if (key == "v") {
        mesh.positions.emplace_back(x[0], x[1], x[2]);
      } else {
        mesh.uvs.emplace_back(x[0], x[1]);
      }
    } else if (key == "g") {
      const std::string name = words.size() > 1 ? std::string(words[1]) : std::string();
      group = mesh.group_index(name);
      if (group < 0) {
        mesh.groups.push_back(name);
        group = static_cast<int>(mesh.groups.size() - 1);
      }
    } else if (key == "f") {
      if (words.size() < 4) fail(path, number, "a face needs at least 3 corners");
      corners.clear();
      for (size_t i = 1; i < words.size(); ++i) {
        const std::string_view corner = words[i];
        const size_t slash = corner.find('/');
        const std::string_view vs = corner.substr(0, slash);
        long v = 0;
        if (!parse_int(vs, v) || v == 0) fail(path, number, "bad face corner " + quoted(corner));
        // 1-based, or negative: counted back from the last vertex so far.
        const long count = static_cast<long>(mesh.positions.size());
        const long vi = v > 0 ? v - 1 : count + v;
        if (vi < 0 || vi >= count) {
          fail(path, number,
               "vertex " + std::to_string(v) + " out of range (" + std::to_string(count) +
                   " vertices so far)");
        }
        int32_t ti = -1;
        if (slash != std::string_view::npos) {
          const std::string_view rest = corner.substr(slash + 1);
          const std::string_view ts = rest.substr(0, rest.find('/'));
          if (!ts.empty()) {
            long t = 0;
            const long uv_count = static_cast<long>(mesh.uvs.size());
            if (!parse_int(ts, t) || t == 0) {
              fail(path, number, "bad face corner " + quoted(corner));
            }
            const long tj = t > 0 ? t - 1 : uv_count + t;
            if (tj < 0 || tj >= uv_count) {
              fail(path, number,
                   "texture coordinate " + std::to_string(t) + " out of range (" +
                       std::to_string(uv_count) + " so far)");
            }
            ti = static_cast<int32_t>(tj);
          }
        }
        corners.emplace_back(static_cast<uint32_t>(vi), ti);
      }
      if (group < 0) {
        mesh.groups.emplace_back();
        group = static_cast<int>(mesh.groups.size() - 1);
      }
      for (size_t i = 1; i + 1 < corners.size(); ++i) {
        mesh.triangles.push_back({corners[0].first, corners[i].first, corners[i + 1].first});
        mesh.triangle_uvs.push_back({corners[0].second, corners[i].second, corners[i + 1].second});
        mesh.triangle_face.push_back(static_cast<uint32_t>(mesh.face_count));
        mesh.triangle_group.push_back(static_cast<uint16_t>(group));
      }
      ++mesh.face_count;
    }
    // Other statements (vn, usemtl, mtllib, s, o, ...) say nothing a body needs.
  });
  if (mesh.positions.empty()) throw AssetError(path + ": no vertices");
  return mesh;
}

MorphTarget read_target(const std::string& path) {
  MorphTarget target;
  target.source = path;
  const std::string text = read_text(path);
  for_each_line(text, [&](std::string_view line, size_t number) {
    const auto words = split(line);
    if (words.empty() || words[0].front() == '#') return;
    if (words.size() != 4) fail(path, number, "expected 'vertex dx dy dz'");
    uint32_t v = 0;
    if (!parse_int(words[0], v)) fail(path, number, "bad vertex index " + quoted(words[0]));
    Eigen::Vector3f d;
    for (int i = 0; i < 3; ++i) {
      if (!parse_float(words[static_cast<size_t>(i) + 1], d[i])) {
        fail(path, number, "not a number: " + quoted(words[static_cast<size_t>(i) + 1]));
      }
    }
    target.vertices.push_back(v);
    target.offsets.push_back(d);
  });
  return target;
}

int MhSkeleton::bone_index(const std::string& name) const {
  for (size_t i = 0; i < bones.size(); ++i) {
    if (bones[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

MhSkeleton read_mhskel(const std::string& path) {
  const nlohmann::json j = read_json(path);
  MhSkeleton skeleton;
  skeleton.source = path;
  std::string where = "the file";
  try {
    where = "'joints'";
    for (const auto& [name, vertices] : j.at("joints").items()) {
      where = "joint '" + name + "'";
      std::vector<uint32_t> list = vertices.get<std::vector<uint32_t>>();
      if (list.empty()) throw AssetError(path + ": " + where + " lists no vertices");
      skeleton.joints[name] = std::move(list);
    }
    where = "'bones'";
    for (const auto& [name, bone] : j.at("bones").items()) {
      where = "bone '" + name + "'";
      MhSkeleton::Bone b;
      b.name = name;
      const auto& parent = bone.at("parent");
      b.parent = parent.is_null() ? std::string() : parent.get<std::string>();
      b.head = bone.at("head").get<std::string>();
      b.tail = bone.at("tail").get<std::string>();
      for (const std::string* joint : {&b.head, &b.tail}) {
        if (!skeleton.joints.count(*joint)) {
          throw AssetError(path + ": " + where + " names joint '" + *joint +
                           "', which 'joints' does not list");
        }
      }
      skeleton.bones.push_back(std::move(b));
    }
  } catch (const nlohmann::json::exception& e) {
    throw AssetError(path + ": " + where + ": " + e.what());
  }
  for (const auto& b : skeleton.bones) {
    if (!b.parent.empty() && skeleton.bone_index(b.parent) < 0) {
      throw AssetError(path + ": bone '" + b.name + "' has parent '" + b.parent +
                       "', which is no bone");
    }
  }
  return skeleton;
}

MhWeights read_mhw(const std::string& path) {
  const nlohmann::json j = read_json(path);
  MhWeights weights;
  weights.source = path;
  std::string where = "'weights'";
  try {
    for (const auto& [bone, list] : j.at("weights").items()) {
      where = "bone '" + bone + "'";
      auto& out = weights.bones[bone];
      for (const auto& pair : list) {
        if (!pair.is_array() || pair.size() != 2) {
          throw AssetError(path + ": " + where + ": expected [vertex, weight] pairs");
        }
        out.emplace_back(pair[0].get<uint32_t>(), pair[1].get<float>());
      }
    }
  } catch (const nlohmann::json::exception& e) {
    throw AssetError(path + ": " + where + ": " + e.what());
  }
  return weights;
}

bool MhProxy::has_tag(const std::string& tag) const {
  return std::find(tags.begin(), tags.end(), lower(tag)) != tags.end();
}

std::vector<Eigen::Vector3f> MhProxy::fit(const std::vector<Eigen::Vector3f>& base) const {
  Eigen::Vector3f factor = Eigen::Vector3f::Ones();
  for (int axis = 0; axis < 3; ++axis) {
    const ScaleRef& s = scale[static_cast<size_t>(axis)];
    if (s.reference > 0.0f) {
      factor[axis] = std::abs(base.at(s.a)[axis] - base.at(s.b)[axis]) / s.reference;
    }
  }
  std::vector<Eigen::Vector3f> out;
  out.reserve(refs.size());
  for (const Ref& r : refs) {
    Eigen::Vector3f p = r.offset.cwiseProduct(factor);
    for (size_t i = 0; i < 3; ++i) {
      if (r.weights[i] != 0.0f) p += r.weights[i] * base.at(r.vertices[i]);
    }
    out.push_back(p);
  }
  return out;
}

MhProxy read_mhclo(const std::string& path) {
  MhProxy proxy;
  proxy.source = path;
  const std::string text = read_text(path);
  enum class Section { kNone, kVerts, kDelete } section = Section::kNone;
  for_each_line(text, [&](std::string_view line, size_t number) {
    const auto words = split(line);
    if (words.empty() || words[0].front() == '#') return;
    if (starts_numeric(words[0])) {
      if (section == Section::kVerts) {
        MhProxy::Ref r;
        if (words.size() == 1) {
          if (!parse_int(words[0], r.vertices[0])) fail(path, number, "bad vertex index");
          r.weights = {1.0f, 0.0f, 0.0f};
        } else if (words.size() == 9) {
          for (size_t i = 0; i < 3; ++i) {
            if (!parse_int(words[i], r.vertices[i])) {
              fail(path, number, "bad vertex index " + quoted(words[i]));
            }
            if (!parse_float(words[i + 3], r.weights[i]) ||
                !parse_float(words[i + 6], r.offset[static_cast<int>(i)])) {
              fail(path, number, "not a number on a vertex line");
            }
          }
        } else {
          fail(path, number,
               "a proxy vertex needs 1 or 9 numbers (3 vertices, 3 weights, 3 offsets), not " +
                   std::to_string(words.size()));
        }
        proxy.refs.push_back(r);
      } else if (section == Section::kDelete) {
        for (size_t i = 0; i < words.size(); ++i) {
          uint32_t a = 0, b = 0;
          if (!parse_int(words[i], a)) fail(path, number, "bad vertex index " + quoted(words[i]));
          b = a;
          if (i + 1 < words.size() && words[i + 1] == "-") {
            if (i + 2 >= words.size() || !parse_int(words[i + 2], b) || b < a) {
              fail(path, number, "bad vertex range after " + quoted(words[i]));
            }
            i += 2;
          }
          for (uint32_t v = a; v <= b; ++v)
            proxy.delete_vertices.push_back(v);
        }
      } else {
        fail(path, number, "numbers outside a 'verts' or 'delete_verts' section");
      }
      return;
    }
    // A key does not end a section (short04.mhclo names its material among its vertices); the
    // next section's key does.
    const std::string key = lower(words[0]);
    if (key == "verts") {
      section = Section::kVerts;
    } else if (key == "delete_verts") {
      section = Section::kDelete;
    } else if (key == "name") {
      proxy.name = rest_of(line, words[0]);
    } else if (key == "obj_file") {
      proxy.obj_file = rest_of(line, words[0]);
    } else if (key == "material") {
      proxy.material = rest_of(line, words[0]);
    } else if (key == "tag") {
      proxy.tags.push_back(lower(rest_of(line, words[0])));
    } else if (key == "x_scale" || key == "y_scale" || key == "z_scale") {
      MhProxy::ScaleRef& s = proxy.scale[static_cast<size_t>(key[0] - 'x')];
      if (words.size() != 4 || !parse_int(words[1], s.a) || !parse_int(words[2], s.b) ||
          !parse_float(words[3], s.reference) || !(s.reference > 0.0f)) {
        fail(path, number, key + " needs two vertex indices and a positive distance");
      }
    }
    // Other keys (uuid, basemesh, z_depth, vertexboneweights_file, ...) are not needed here.
  });
  if (proxy.refs.empty()) throw AssetError(path + ": no 'verts' section with proxy vertices");
  if (proxy.obj_file.empty()) throw AssetError(path + ": no 'obj_file'");
  std::sort(proxy.delete_vertices.begin(), proxy.delete_vertices.end());
  proxy.delete_vertices.erase(
      std::unique(proxy.delete_vertices.begin(), proxy.delete_vertices.end()),
      proxy.delete_vertices.end());
  return proxy;
}

MhMaterial read_mhmat(const std::string& path) {
  MhMaterial material;
  material.source = path;
  const std::string text = read_text(path);
  const fs::path folder = fs::path(path).parent_path();
  auto flag = [&](std::string_view value, size_t number, const std::string& key) {
    const std::string v = lower(value);
    if (v == "true" || v == "1") return true;
    if (v == "false" || v == "0") return false;
    fail(path, number, key + " must be True or False, not " + quoted(value));
  };
  for_each_line(text, [&](std::string_view line, size_t number) {
    const auto words = split(line);
    if (words.empty() || words[0].front() == '#' || words[0].substr(0, 2) == "//") return;
    const std::string key(words[0]);
    if (key == "name") {
      material.name = rest_of(line, words[0]);
    } else if (key == "diffuseColor") {
      if (words.size() != 4) fail(path, number, "diffuseColor needs 3 numbers");
      for (int i = 0; i < 3; ++i) {
        if (!parse_float(words[static_cast<size_t>(i) + 1], material.diffuse_colour[i])) {
          fail(path, number, "not a number: " + quoted(words[static_cast<size_t>(i) + 1]));
        }
      }
    } else if (key == "diffuseTexture") {
      const std::string file = rest_of(line, words[0]);
      if (file.empty()) fail(path, number, "diffuseTexture names no file");
      material.diffuse_texture = (folder / file).lexically_normal().string();
    } else if (key == "transparent") {
      if (words.size() != 2) fail(path, number, "transparent needs one value");
      material.transparent = flag(words[1], number, key);
    } else if (key == "backfaceCull") {
      if (words.size() != 2) fail(path, number, "backfaceCull needs one value");
      material.backface_cull = flag(words[1], number, key);
    }
    // Normal, AO and bump maps, litspheres and shader settings: not drawn here.
  });
  return material;
}

std::vector<std::string> read_macro_variables(const std::string& path) {
  const nlohmann::json j = read_json(path);
  std::vector<std::string> out;
  try {
    for (const auto& group : j) {
      if (!group.is_object() || !group.contains("group")) continue;
      const std::string name = group.at("group").get<std::string>();
      if (name.rfind("macrodetails", 0) != 0) continue;
      for (const auto& m : group.at("modifiers")) {
        if (m.contains("macrovar")) out.push_back(m.at("macrovar").get<std::string>());
      }
    }
  } catch (const nlohmann::json::exception& e) {
    throw AssetError(path + ": its macrodetails groups: " + e.what());
  }
  if (out.empty()) throw AssetError(path + ": no macrodetails modifiers");
  return out;
}

// ---- Macro modifiers ----

namespace {

// The value of one factor for the sliders; NaN for a word that is no factor.
double factor(const std::string& word, const MacroSliders& s) {
  const auto low = [](double x) { return std::max(0.0, 1.0 - 2.0 * x); };
  const auto high = [](double x) { return std::max(0.0, 2.0 * x - 1.0); };
  const auto middle = [&](double x) { return 1.0 - low(x) - high(x); };
  const double ethnic_sum = s.ethnic[0] + s.ethnic[1] + s.ethnic[2];
  const auto ethnic = [&](size_t i) {
    return ethnic_sum > 0 ? s.ethnic[i] / ethnic_sum : 1.0 / 3.0;
  };
  if (word == "universal") return 1.0;
  if (word == "female") return 1.0 - s.gender;
  if (word == "male") return s.gender;
  if (word == "young") return 2.0 * (1.0 - s.age);
  if (word == "old") return 2.0 * s.age - 1.0;
  if (word == "child" || word == "baby") return 0.0;  // adults only
  if (word == "minmuscle") return low(s.muscle);
  if (word == "averagemuscle") return middle(s.muscle);
  if (word == "maxmuscle") return high(s.muscle);
  if (word == "minweight") return low(s.weight);
  if (word == "averageweight") return middle(s.weight);
  if (word == "maxweight") return high(s.weight);
  if (word == "minheight") return low(s.height);
  if (word == "maxheight") return high(s.height);
  if (word == "uncommonproportions") return low(s.proportions);
  if (word == "idealproportions") return high(s.proportions);
  if (word == "african") return ethnic(0);
  if (word == "asian") return ethnic(1);
  if (word == "caucasian") return ethnic(2);
  return std::nan("");
}

std::vector<std::string> words_of(const std::string& stem) {
  std::vector<std::string> words;
  std::stringstream in(stem);
  std::string w;
  while (std::getline(in, w, '-'))
    words.push_back(w);
  return words;
}

}  // namespace

std::string macro_target_group(const std::string& stem) {
  std::string group;
  const auto set = [&](const char* g) {
    if (group.empty() || group == "universal") group = g;
  };
  const MacroSliders probe;
  for (const std::string& w : words_of(stem)) {
    if (std::isnan(factor(w, probe))) {
      throw std::invalid_argument("macro target '" + stem + "': unknown word '" + w + "'");
    }
    if (w == "universal") set("universal");
    if (w == "african" || w == "asian" || w == "caucasian") set("ethnic");
    if (w == "minheight" || w == "maxheight") set("height");
    if (w == "uncommonproportions" || w == "idealproportions") set("proportions");
  }
  if (group.empty()) {
    throw std::invalid_argument("macro target '" + stem +
                                "': no group (universal, an ethnic group, height or proportions)");
  }
  return group;
}

double macro_target_weight(const std::string& stem, const MacroSliders& sliders) {
  if (sliders.age < 0.5 - 1e-9) {
    throw std::invalid_argument("macro sliders: age " + std::to_string(sliders.age) +
                                " is below 0.5 (25 years); the pack has adult targets only");
  }
  macro_target_group(stem);  // throws for a stem that is no macro target
  double w = 1.0;
  for (const std::string& word : words_of(stem))
    w *= factor(word, sliders);
  return w;
}

}  // namespace ego3dpose::sim
