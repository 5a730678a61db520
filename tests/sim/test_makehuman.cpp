// MakeHuman's formats and bodies: every reader on small files written here (good ones, and
// malformed or truncated ones whose error names the file and the line), macro-target weights
// summing as documented, trilinear texture sampling, a textured triangle's pixel, and on the real
// pack (../shared/data/body/makehuman; those tests skip without it) bodies at the subject's
// height with our joints where our skeleton has them, drawn exactly where rays hit them, and the
// same seed giving the same image.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <zlib.h>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/preproc/preprocess.hpp>
#include <ego3dpose/sim/makehuman.hpp>
#include <ego3dpose/sim/synth.hpp>

namespace ego3dpose::sim {
namespace {

namespace fs = std::filesystem;

const fs::path kPack = fs::path(EGO3DPOSE_SHARED_DIR) / "data" / "body" / "makehuman";

class Fixtures : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("ego3dpose_makehuman_" +
            std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string write(const std::string& name, const std::string& text) const {
    const fs::path p = dir_ / name;
    std::ofstream(p, std::ios::binary) << text;
    return p.string();
  }
  std::string write_gz(const std::string& name, const std::string& text) const {
    const fs::path p = dir_ / name;
    gzFile f = gzopen(p.c_str(), "wb");
    gzwrite(f, text.data(), static_cast<unsigned>(text.size()));
    gzclose(f);
    return p.string();
  }
  fs::path dir_;
};

// The error `f` throws, or "" when it throws none.
template <typename F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const AssetError& e) {
    return e.what();
  }
  return "";
}

// Its message names the file and the line.
void expect_names(const std::string& message, const std::string& path, int line) {
  EXPECT_NE(message.find(path + ":" + std::to_string(line) + ":"), std::string::npos) << message;
}

TEST_F(Fixtures, ObjReadsPositionsUvsGroupsAndFansPolygonsIntoTriangles) {
  const std::string path = write("m.obj",
                                 "# a quad and a triangle\n"
                                 "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
                                 "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                                 "g body\ns off\n"
                                 "f 1/1 2/2 3/3 4/4\n"
                                 "g helper-tights\n"
                                 "f -4/1 -3/2 -1\n");
  const ObjMesh m = read_obj(path);
  ASSERT_EQ(m.positions.size(), 4u);
  ASSERT_EQ(m.uvs.size(), 4u);
  EXPECT_EQ(m.face_count, 2u);
  ASSERT_EQ(m.triangles.size(), 3u);
  EXPECT_EQ(m.triangles[0], (std::array<uint32_t, 3>{0, 1, 2}));
  EXPECT_EQ(m.triangles[1], (std::array<uint32_t, 3>{0, 2, 3}));
  EXPECT_EQ(m.triangles[2], (std::array<uint32_t, 3>{0, 1, 3}));  // negative: from the end
  EXPECT_EQ(m.triangle_uvs[1], (std::array<int32_t, 3>{0, 2, 3}));
  EXPECT_EQ(m.triangle_uvs[2], (std::array<int32_t, 3>{0, 1, -1}));
  EXPECT_EQ(m.triangle_face, (std::vector<uint32_t>{0, 0, 1}));
  EXPECT_EQ(m.groups, (std::vector<std::string>{"body", "helper-tights"}));
  EXPECT_EQ(m.triangle_group, (std::vector<uint16_t>{0, 0, 1}));
  EXPECT_EQ(m.group_index("helper-tights"), 1);
  EXPECT_FLOAT_EQ(m.uvs[2].y(), 1.0f);
}

TEST_F(Fixtures, ObjErrorsNameTheFileAndTheLine) {
  const std::string short_vertex = write("a.obj", "v 0 0 0\nv 1 0\n");
  expect_names(error_of([&] { read_obj(short_vertex); }), short_vertex, 2);
  const std::string bad_number = write("b.obj", "v 0 0 0\nvt 0.5 x\n");
  expect_names(error_of([&] { read_obj(bad_number); }), bad_number, 2);
  // A file cut after its first vertices: the faces point past them.
  const std::string truncated = write("c.obj", "v 0 0 0\nv 1 0 0\n\nf 1 2 3\n");
  const std::string message = error_of([&] { read_obj(truncated); });
  expect_names(message, truncated, 4);
  EXPECT_NE(message.find("out of range"), std::string::npos) << message;
  const std::string two_corners = write("d.obj", "v 0 0 0\nv 1 0 0\nf 1 2\n");
  expect_names(error_of([&] { read_obj(two_corners); }), two_corners, 3);
  const std::string bad_uv = write("e.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/2 3/1\n");
  expect_names(error_of([&] { read_obj(bad_uv); }), bad_uv, 5);
  EXPECT_NE(error_of([&] { read_obj((dir_ / "absent.obj").string()); }).find("absent.obj"),
            std::string::npos);
}

TEST_F(Fixtures, TargetsReadPlainAndGzippedAndNameTheLineOfAnError) {
  const std::string text = "# basemesh hm08\n0 .1 0 -0.2\n\n7 -.016 1e-2 3\n";
  for (const std::string& path : {write("t.target", text), write_gz("t.target.gz", text)}) {
    const MorphTarget t = read_target(path);
    ASSERT_EQ(t.vertices, (std::vector<uint32_t>{0, 7})) << path;
    EXPECT_FLOAT_EQ(t.offsets[0].x(), 0.1f);
    EXPECT_FLOAT_EQ(t.offsets[0].z(), -0.2f);
    EXPECT_FLOAT_EQ(t.offsets[1].x(), -0.016f);
    EXPECT_FLOAT_EQ(t.offsets[1].y(), 0.01f);
  }
  const std::string short_line = write("s.target", "# x\n1 0 0 0\n2 0.5 0.5\n");
  expect_names(error_of([&] { read_target(short_line); }), short_line, 3);
  const std::string bad_index = write_gz("b.target.gz", "1 0 0 0\nx 0 0 0\n");
  expect_names(error_of([&] { read_target(bad_index); }), bad_index, 2);
  // A gzip stream cut short: an error naming the file and the line it ended on.
  std::string many;
  for (int i = 0; i < 20000; ++i)
    many += std::to_string(i) + " 0.123 -0.456 0.789\n";
  const std::string whole = write_gz("whole.target.gz", many);
  std::string bytes(fs::file_size(whole), '\0');
  std::ifstream(whole, std::ios::binary)
      .read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  const std::string cut = write("cut.target.gz", bytes.substr(0, bytes.size() / 2));
  const std::string message = error_of([&] { read_target(cut); });
  EXPECT_NE(message.find(cut + ":"), std::string::npos) << message;
  EXPECT_NE(message.find("truncated"), std::string::npos) << message;
}

TEST_F(Fixtures, SkeletonsAndWeightsReadTheirJsonAndNameWhatIsWrong) {
  const std::string skel = write("s.mhskel", R"({
    "name": "test", "joints": {"root____head": [0, 1], "root____tail": [2],
                               "arm____head": [2], "arm____tail": [3]},
    "bones": {"root": {"head": "root____head", "tail": "root____tail", "parent": null},
              "arm": {"head": "arm____head", "tail": "arm____tail", "parent": "root"}}})");
  const MhSkeleton s = read_mhskel(skel);
  ASSERT_EQ(s.bones.size(), 2u);
  const int arm = s.bone_index("arm");
  ASSERT_GE(arm, 0);
  EXPECT_EQ(s.bones[static_cast<size_t>(arm)].parent, "root");
  EXPECT_EQ(s.bones[static_cast<size_t>(s.bone_index("root"))].parent, "");
  EXPECT_EQ(s.joints.at("root____head"), (std::vector<uint32_t>{0, 1}));

  // Truncated JSON: the parser's line.
  const std::string cut = write("cut.mhskel", "{\n \"joints\": {\"a\": [0,\n");
  std::string message = error_of([&] { read_mhskel(cut); });
  EXPECT_NE(message.find(cut), std::string::npos) << message;
  EXPECT_NE(message.find("line 3"), std::string::npos) << message;
  const std::string unknown = write("u.mhskel", R"({"joints": {"a": [0]},
    "bones": {"b": {"head": "a", "tail": "nowhere", "parent": null}}})");
  message = error_of([&] { read_mhskel(unknown); });
  EXPECT_NE(message.find("bone 'b'"), std::string::npos) << message;
  EXPECT_NE(message.find("nowhere"), std::string::npos) << message;
  const std::string wrong_type = write("w.mhskel", R"({"joints": {"a": "zero"}, "bones": {}})");
  message = error_of([&] { read_mhskel(wrong_type); });
  EXPECT_NE(message.find("joint 'a'"), std::string::npos) << message;

  const std::string weights = write("w.mhw", R"({"weights": {"root": [[0, 0.5], [1, 1.0]]}})");
  const MhWeights w = read_mhw(weights);
  ASSERT_EQ(w.bones.at("root").size(), 2u);
  EXPECT_FLOAT_EQ(w.bones.at("root")[0].second, 0.5f);
  const std::string bad = write("b.mhw", R"({"weights": {"arm": [[0, 0.5], [1]]}})");
  message = error_of([&] { read_mhw(bad); });
  EXPECT_NE(message.find(bad), std::string::npos) << message;
  EXPECT_NE(message.find("bone 'arm'"), std::string::npos) << message;
}

TEST_F(Fixtures, ModifiersNameTheMacroVariables) {
  const std::string good = write("m.json", R"([
    {"group": "torso", "modifiers": [{"target": "torso-scale-depth-decr|incr"}]},
    {"group": "macrodetails", "modifiers": [{"macrovar": "Gender"}, {"macrovar": "Age"}]},
    {"group": "macrodetails-height", "modifiers": [{"macrovar": "Height"}]}])");
  EXPECT_EQ(read_macro_variables(good), (std::vector<std::string>{"Gender", "Age", "Height"}));
  const std::string cut = write("cut.json", "[\n {\"group\": \"macrodetails\",\n");
  const std::string message = error_of([&] { read_macro_variables(cut); });
  EXPECT_NE(message.find(cut), std::string::npos) << message;
  EXPECT_NE(message.find("line"), std::string::npos) << message;
  const std::string none = write("none.json", R"([{"group": "torso", "modifiers": []}])");
  EXPECT_NE(error_of([&] { read_macro_variables(none); }).find("no macrodetails"),
            std::string::npos);
}

TEST_F(Fixtures, ProxiesReadBindingsScalesAndDeletedVerticesAndFitTheBase) {
  const std::string path = write("p.mhclo",
                                 "# a proxy\nname Test Suit\nobj_file p.obj\ntag Male\n"
                                 "x_scale 0 1 2.0\ny_scale 0 2 1.0\nz_scale 0 3 0.5\n"
                                 "material p.mhmat\nverts 0\n"
                                 "  2\n"
                                 "0 1 2 0.5 0.25 0.25 0.1 0.2 0.3\n"
                                 "delete_verts\n3 5 - 7 9\n");
  const MhProxy p = read_mhclo(path);
  EXPECT_EQ(p.name, "Test Suit");
  EXPECT_EQ(p.obj_file, "p.obj");
  EXPECT_EQ(p.material, "p.mhmat");
  EXPECT_TRUE(p.has_tag("male"));
  ASSERT_EQ(p.refs.size(), 2u);
  EXPECT_EQ(p.delete_vertices, (std::vector<uint32_t>{3, 5, 6, 7, 9}));
  // Base: the scale pairs are 4, 2 and 0.5 apart along x, y, z: scales 2, 2 and 1.
  const std::vector<Eigen::Vector3f> base{{0, 0, 0}, {4, 0, 0}, {0, 2, 0}, {0, 0, 0.5f}};
  const std::vector<Eigen::Vector3f> fitted = p.fit(base);
  ASSERT_EQ(fitted.size(), 2u);
  EXPECT_TRUE(fitted[0].isApprox(base[2]));
  const Eigen::Vector3f expected =
      0.5f * base[0] + 0.25f * base[1] + 0.25f * base[2] + Eigen::Vector3f(0.2f, 0.4f, 0.3f);
  EXPECT_TRUE(fitted[1].isApprox(expected, 1e-5f)) << fitted[1].transpose();

  // A file cut in the middle of a vertex line.
  const std::string cut =
      write("cut.mhclo", "obj_file x.obj\nverts 0\n1 2 3 0.5 0.25 0.25 0.1 0.2 0.3\n4 5 6 0.5\n");
  expect_names(error_of([&] { read_mhclo(cut); }), cut, 4);
  const std::string stray = write("stray.mhclo", "obj_file x.obj\n1 2 3\n");
  expect_names(error_of([&] { read_mhclo(stray); }), stray, 2);
  const std::string range =
      write("range.mhclo", "obj_file x.obj\nverts 0\n1\ndelete_verts\n9 - 3\n");
  expect_names(error_of([&] { read_mhclo(range); }), range, 5);
  const std::string scale = write("scale.mhclo", "obj_file x.obj\nx_scale 1 2\nverts 0\n1\n");
  expect_names(error_of([&] { read_mhclo(scale); }), scale, 2);
}

TEST_F(Fixtures, MaterialsReadColoursTexturesAndFlagsAndNameTheLineOfAnError) {
  fs::create_directories(dir_ / "skins" / "a");
  const std::string path = write("skins/a/a.mhmat",
                                 "# material\n// comment\nname skin A\n"
                                 "diffuseColor 1.0 0.95 0.85\n"
                                 "diffuseTexture ../textures/a_diffuse.png\n"
                                 "normalmapTexture a_normal.png\n"
                                 "transparent True\nbackfaceCull False\n"
                                 "shaderConfig spec True\n");
  const MhMaterial m = read_mhmat(path);
  EXPECT_EQ(m.name, "skin A");
  EXPECT_FLOAT_EQ(m.diffuse_colour.z(), 0.85f);
  EXPECT_EQ(m.diffuse_texture, (dir_ / "skins" / "textures" / "a_diffuse.png").string());
  EXPECT_TRUE(m.transparent);
  EXPECT_FALSE(m.backface_cull);
  const std::string colour = write("c.mhmat", "name c\ndiffuseColor 1.0 x 0.5\n");
  expect_names(error_of([&] { read_mhmat(colour); }), colour, 2);
  const std::string flag = write("f.mhmat", "name f\n\ntransparent maybe\n");
  expect_names(error_of([&] { read_mhmat(flag); }), flag, 3);
}

TEST_F(Fixtures, AMissingTextureIsDrawnInAFlatColourAndAnAlphaTextureIsAlphaTested) {
  const std::string missing =
      write("m.mhmat", "name m\ndiffuseColor 0.5 0.25 0.5\ndiffuseTexture nowhere.png\n");
  const SurfaceMaterial flat =
      surface_material(read_mhmat(missing), "m", 64, Eigen::Vector3f(0.8f, 0.8f, 0.8f));
  EXPECT_EQ(flat.texture, nullptr);
  // The diffuse colour's hue (its brightest channel made 1) times the fallback.
  EXPECT_TRUE(flat.colour.isApprox(Eigen::Vector3f(0.8f, 0.4f, 0.8f))) << flat.colour.transpose();
  EXPECT_TRUE(flat.albedo(0.5f, 0.5f, 0.0f).isApprox(flat.colour));

  cv::Mat rgba(8, 8, CV_8UC4, cv::Scalar(10, 20, 30, 255));
  rgba(cv::Rect(0, 0, 4, 8)).setTo(cv::Scalar(10, 20, 30, 0));
  ASSERT_TRUE(cv::imwrite((dir_ / "hair.png").string(), rgba));
  const std::string hair =
      write("hair.mhmat", "name hair\ndiffuseTexture hair.png\ntransparent True\n");
  const SurfaceMaterial cards =
      surface_material(read_mhmat(hair), "hair", 64, Eigen::Vector3f(0.8f, 0.8f, 0.8f));
  ASSERT_NE(cards.texture, nullptr);
  EXPECT_TRUE(cards.alpha_test);
  float alpha = 0.0f;
  const Eigen::Vector3f c = cards.albedo(0.9f, 0.5f, 0.0f, &alpha);
  EXPECT_NEAR(alpha, 1.0f, 1e-6f);
  EXPECT_NEAR(c.x(), 30.0f / 255.0f, 1e-5f);  // RGB from OpenCV's BGR
  cards.albedo(0.1f, 0.5f, 0.0f, &alpha);
  EXPECT_NEAR(alpha, 0.0f, 1e-6f);
}

TEST(MakeHumanConfig, KeysAreCheckedByName) {
  const auto load = [](const std::string& yaml) {
    ConfigReader reader = ConfigReader::from_string(yaml, "test.yaml");
    SynthConfig c;
    c.load(reader);
    return c;
  };
  const auto message = [&](const std::string& yaml) {
    try {
      load(yaml);
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message("body: makehuman\n").find("makehuman_pack"), std::string::npos);
  EXPECT_NE(
      message("body: mixed\nmesh_fraction: 0\nmakehuman_fraction: 0.5\n").find("makehuman_pack"),
      std::string::npos);
  EXPECT_NE(message("body: mixed\nbody_meshes: [a.glb]\nmakehuman_pack: p\n"
                    "mesh_fraction: 0.6\nmakehuman_fraction: 0.5\n")
                .find("makehuman_fraction"),
            std::string::npos);
  EXPECT_NE(message("body: people\n").find("body"), std::string::npos);
  // Mixed without a MakeHuman share needs no pack, and without a mesh share no meshes.
  EXPECT_EQ(message("body: mixed\nbody_meshes: [a.glb]\n"), "");
  EXPECT_EQ(message("body: mixed\nmesh_fraction: 0\nmakehuman_fraction: 0.5\nmakehuman_pack: p\n"),
            "");
  const SynthConfig c = load("body: makehuman\nmakehuman_pack: ../pack\n");
  EXPECT_EQ(c.makehuman_pack, "../pack");
  EXPECT_EQ(c.makehuman_fraction, 0.0);
}

// Every macro target name of the pack's scheme (the files it has, and the child ages it lacks).
std::vector<std::string> macro_stems() {
  std::vector<std::string> stems;
  const std::vector<std::string> genders{"female", "male"}, ages{"young", "old"};
  const std::vector<std::string> muscles{"minmuscle", "averagemuscle", "maxmuscle"};
  const std::vector<std::string> weights{"minweight", "averageweight", "maxweight"};
  for (const auto& g : genders) {
    for (const auto& a : ages) {
      for (const char* e : {"african", "asian", "caucasian"})
        stems.push_back(std::string(e) + "-" + g + "-" + a);
      for (const auto& m : muscles) {
        for (const auto& w : weights) {
          const std::string body = g + "-" + a + "-" + m + "-" + w;
          stems.push_back("universal-" + body);
          stems.push_back(body + "-minheight");
          stems.push_back(body + "-maxheight");
          stems.push_back(body + "-idealproportions");
          stems.push_back(body + "-uncommonproportions");
        }
      }
    }
  }
  return stems;
}

TEST(MacroTargets, WeightsAreProductsOfFactorsAndSumAsDocumented) {
  const auto stems = macro_stems();
  ASSERT_EQ(stems.size(), 192u);  // the pack's 192 adult targets
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int trial = 0; trial < 50; ++trial) {
    MacroSliders s;
    s.gender = u(rng);
    s.age = 0.5 + 0.5 * u(rng);
    s.muscle = u(rng);
    s.weight = u(rng);
    s.height = u(rng);
    s.proportions = u(rng);
    s.ethnic = {u(rng), u(rng), u(rng)};
    std::map<std::string, double> sum;
    for (const auto& stem : stems)
      sum[macro_target_group(stem)] += macro_target_weight(stem, s);
    EXPECT_NEAR(sum["universal"], 1.0, 1e-9);
    EXPECT_NEAR(sum["ethnic"], 1.0, 1e-9);
    EXPECT_NEAR(sum["height"], std::abs(2 * s.height - 1), 1e-9);
    EXPECT_NEAR(sum["proportions"], std::abs(2 * s.proportions - 1), 1e-9);
  }
  MacroSliders s;
  s.gender = 0.8;
  s.age = 0.75;
  s.muscle = 0.7;
  s.weight = 0.3;
  s.height = 0.9;
  // male 0.8 · young 0.5 · maxmuscle 0.4 · minweight 0.4 · maxheight 0.8
  EXPECT_NEAR(macro_target_weight("male-young-maxmuscle-minweight-maxheight", s),
              0.8 * 0.5 * 0.4 * 0.4 * 0.8, 1e-12);
  EXPECT_NEAR(macro_target_weight("universal-female-old-averagemuscle-averageweight", s),
              0.2 * 0.5 * 0.6 * 0.6, 1e-12);
  EXPECT_NEAR(macro_target_weight("asian-male-old", s), 0.8 * 0.5 / 3, 1e-12);
  EXPECT_EQ(macro_target_group("female-old-minmuscle-maxweight-idealproportions"), "proportions");
  EXPECT_THROW(macro_target_group("female-young-tallish"), std::invalid_argument);
  EXPECT_THROW(macro_target_group("female-young"), std::invalid_argument);
  s.age = 0.3;
  EXPECT_THROW(macro_target_weight("asian-male-old", s), std::invalid_argument);
}

TEST(TextureSampling, BilinearWithVUpAndMipLevelsAverage) {
  // 2×2 BGR: top row red, green; bottom row blue, white (in RGB).
  cv::Mat image(2, 2, CV_8UC3);
  image.at<cv::Vec3b>(0, 0) = {0, 0, 255};
  image.at<cv::Vec3b>(0, 1) = {0, 255, 0};
  image.at<cv::Vec3b>(1, 0) = {255, 0, 0};
  image.at<cv::Vec3b>(1, 1) = {255, 255, 255};
  const Texture t = Texture::from_image(image);
  EXPECT_EQ(t.levels(), 2);
  EXPECT_FALSE(t.has_alpha());
  // Texel centres: (0.25, 0.75) is the top-left texel (v up).
  EXPECT_TRUE(t.sample(0.25f, 0.75f).isApprox(Eigen::Vector4f(1, 0, 0, 1)));
  EXPECT_TRUE(t.sample(0.75f, 0.25f).isApprox(Eigen::Vector4f(1, 1, 1, 1)));
  EXPECT_TRUE(t.sample(0.0f, 0.0f).isApprox(Eigen::Vector4f(0, 0, 1, 1)));  // clamped to the edge
  // Halfway between the top two texels.
  EXPECT_TRUE(t.sample(0.5f, 0.75f).isApprox(Eigen::Vector4f(0.5f, 0.5f, 0, 1), 1e-5f));
  // Level 1 is the mean; level 0.5 halfway between.
  const Eigen::Vector4f mean(0.5f, 0.5f, 0.5f, 1.0f);
  EXPECT_TRUE(t.sample(0.25f, 0.75f, 1.0f).isApprox(mean, 0.01f));
  EXPECT_TRUE(t.mean().isApprox(mean, 0.01f));
  EXPECT_TRUE(
      t.sample(0.25f, 0.75f, 0.5f).isApprox(0.5f * (Eigen::Vector4f(1, 0, 0, 1) + mean), 0.01f));
  EXPECT_THROW(Texture::from_image(cv::Mat()), std::invalid_argument);
}

// A camera looking along +z at a textured square 1 m away, lit by ambient light alone.
struct TexturedScene {
  TexturedScene(const cv::Mat& image, bool alpha_test) {
    KannalaBrandtCamera::Params p;
    p.width = p.height = 64;
    p.fx = p.fy = 40.0;
    p.cx = p.cy = 31.5;
    camera = std::make_unique<KannalaBrandtCamera>(p);
    rays = std::make_unique<CameraRays>(*camera);
    // World = camera frame. The square spans x, y in [−0.5, 0.5] at z = 1; u along x, v along −y
    // (up in the image).
    mesh.positions = {{-0.5f, -0.5f, 1}, {0.5f, -0.5f, 1}, {0.5f, 0.5f, 1}, {-0.5f, 0.5f, 1}};
    mesh.normals.assign(4, Eigen::Vector3f(0, 0, -1));
    triangles = {{0, 1, 2}, {0, 2, 3}};
    mesh.triangles = &triangles;
    mesh.triangle_segment = {kSegChest, kSegChest};
    mesh.triangle_material = {0, 0};
    const std::array<Eigen::Vector2f, 4> uv{{{0, 1}, {1, 1}, {1, 0}, {0, 0}}};
    surface.triangle_uvs = {{uv[0], uv[1], uv[2]}, {uv[0], uv[2], uv[3]}};
    surface.triangle_material = {0, 0};
    SurfaceMaterial m;
    m.texture = std::make_shared<const Texture>(Texture::from_image(image));
    m.colour = {1.0f, 0.5f, 1.0f};
    m.alpha_test = alpha_test;
    surface.materials = {m};
    surface.compute_uv_density(mesh.positions, triangles);
    mesh.surface = &surface;
    mesh.bvh.build(mesh.positions, triangles);
    env.ambient = 1.0f;
    env.sun = 0.0f;
    env.vignette = 0.0f;
    env.light_rgb = {1, 1, 1};
    env.sun_direction_world = {0, 0, -1};  // below the floor: no floor shadows to draw
    env.floor_texture = cv::Mat(2, 2, CV_8UC3, cv::Scalar(30, 30, 30));
    env.wall_texture = env.floor_texture;
    env.room_min = {-50, -50};
    env.room_max = {50, 50};
    // One capsule where the square is, for the renderer's culling.
    capsules.push_back({Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0, 0, 1), 0.8, Material::kShirt});
  }
  // Renders, and returns the image and labels.
  void render(cv::Mat& bgr, cv::Mat& labels) const {
    RenderInputs in;
    in.T_world_from_cam = Eigen::Isometry3d::Identity();
    in.capsules = &capsules;
    in.mesh = &mesh;
    in.subject = &subject;
    in.environment = &env;
    render_view(*rays, in, bgr, &labels);
  }
  std::unique_ptr<CameraModel> camera;
  std::unique_ptr<CameraRays> rays;
  std::vector<std::array<uint32_t, 3>> triangles;
  PosedMesh mesh;
  MeshSurface surface;
  Environment env;
  Subject subject;
  std::vector<Capsule> capsules;
};

TEST(TexturedMesh, APixelShowsItsTexelTimesTheMaterialColourAndTheLight) {
  // Quadrants: top-left red, top-right green, bottom-left blue, bottom-right grey (BGR).
  cv::Mat image(64, 64, CV_8UC3);
  for (int y = 0; y < 64; ++y) {
    for (int x = 0; x < 64; ++x) {
      image.at<cv::Vec3b>(y, x) = y < 32
                                      ? (x < 32 ? cv::Vec3b(0, 0, 200) : cv::Vec3b(0, 200, 0))
                                      : (x < 32 ? cv::Vec3b(200, 0, 0) : cv::Vec3b(100, 100, 100));
    }
  }
  const TexturedScene scene(image, false);
  cv::Mat bgr, labels;
  scene.render(bgr, labels);
  int checked = 0;
  for (int y = 0; y < 64; ++y) {
    for (int x = 0; x < 64; ++x) {
      const Eigen::Vector3d ray = scene.camera->unproject(Eigen::Vector2d(x, y)).normalized();
      if (ray.z() <= 0) continue;
      const Eigen::Vector3d hit = ray / ray.z();  // on z = 1
      const double u = hit.x() + 0.5, v = 0.5 - hit.y();
      if (std::abs(u - 0.5) < 0.1 || std::abs(v - 0.5) < 0.1 || u < 0.05 || u > 0.95 || v < 0.05 ||
          v > 0.95) {
        continue;  // near an edge of a quadrant: filtered across it
      }
      ASSERT_EQ(labels.at<uint8_t>(y, x), kSegChest) << x << "," << y;
      // RGB of the quadrant (v up: v > 0.5 is the image's top half), times the material colour
      // and the facing term (0.75 + 0.25 cos), with ambient 1.
      const Eigen::Vector3f rgb =
          v > 0.5 ? (u < 0.5 ? Eigen::Vector3f(200, 0, 0) : Eigen::Vector3f(0, 200, 0))
                  : (u < 0.5 ? Eigen::Vector3f(0, 0, 200) : Eigen::Vector3f(100, 100, 100));
      const float facing = 0.75f + 0.25f * static_cast<float>(ray.z());
      const Eigen::Vector3f expected = rgb.cwiseProduct(Eigen::Vector3f(1.0f, 0.5f, 1.0f)) * facing;
      const cv::Vec3b got = bgr.at<cv::Vec3b>(y, x);
      EXPECT_NEAR(got[2], expected.x(), 1.5) << x << "," << y;
      EXPECT_NEAR(got[1], expected.y(), 1.5) << x << "," << y;
      EXPECT_NEAR(got[0], expected.z(), 1.5) << x << "," << y;
      ++checked;
    }
  }
  EXPECT_GT(checked, 300);
}

TEST(TexturedMesh, AlphaTestedCardsLetRaysThroughWhereTransparent) {
  // Left half opaque, right half transparent.
  cv::Mat image(16, 16, CV_8UC4, cv::Scalar(50, 100, 150, 255));
  image(cv::Rect(8, 0, 8, 16)).setTo(cv::Scalar(50, 100, 150, 0));
  const TexturedScene scene(image, true);
  cv::Mat bgr, labels;
  scene.render(bgr, labels);
  int opaque = 0, through = 0;
  for (int y = 0; y < 64; ++y) {
    for (int x = 0; x < 64; ++x) {
      const Eigen::Vector3d ray = scene.camera->unproject(Eigen::Vector2d(x, y)).normalized();
      if (ray.z() <= 0) continue;
      const Eigen::Vector3d hit = ray / ray.z();
      const double u = hit.x() + 0.5;
      if (std::abs(hit.y()) > 0.45 || u < 0.05 || u > 0.95 || std::abs(u - 0.5) < 0.1) continue;
      const bool shown = labels.at<uint8_t>(y, x) != kBackgroundLabel;
      EXPECT_EQ(shown, u < 0.5) << x << "," << y;
      (u < 0.5 ? opaque : through) += 1;
      // The joint-occlusion rays see the same surface.
      TriangleBvh::Hit h;
      EXPECT_EQ(
          intersect_mesh(scene.mesh, Eigen::Vector3f::Zero(), ray.cast<float>(), 1e-4f, 10.0f, h),
          u < 0.5);
    }
  }
  EXPECT_GT(opaque, 100);
  EXPECT_GT(through, 100);
}

// ---- The real pack ----

const MakeHumanPack& pack() {
  if (!fs::exists(kPack)) {
    std::printf("no %s: skipping\n", kPack.c_str());
    std::exit(77);
  }
  static const MakeHumanPack p(kPack.string());
  return p;
}

double height_of(const MakeHumanBody& body) {
  float lo = 1e9f, hi = -1e9f;
  const SkinnedMesh& m = body.body.mesh();
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    if (body.surface.triangle_material[t] != 0) continue;  // skin only
    for (uint32_t v : m.triangles[t]) {
      lo = std::min(lo, m.positions[v].z());
      hi = std::max(hi, m.positions[v].z());
    }
  }
  return static_cast<double>(hi - lo);
}

TEST(MakeHumanPackTest, ReadsTheWholePack) {
  const MakeHumanPack& p = pack();
  EXPECT_EQ(p.target_count(), 192u);
  EXPECT_EQ(p.base_mesh().positions.size(), 19158u);
  int female_skins = 0, outfits = 0, shoes = 0, hair = 0;
  for (const auto& s : p.skins()) {
    female_skins += s.female;
    EXPECT_NE(s.material.texture, nullptr) << s.name;
  }
  for (const auto& g : p.garments()) {
    outfits += g.kind == MakeHumanPack::GarmentKind::kOutfit;
    shoes += g.kind == MakeHumanPack::GarmentKind::kShoes;
    hair += g.kind == MakeHumanPack::GarmentKind::kHair;
    EXPECT_NE(g.material.texture, nullptr) << g.name;
  }
  EXPECT_EQ(p.skins().size(), 5u);  // four, and a dark-skinned female tinted from a light one
  EXPECT_EQ(female_skins, 3);
  EXPECT_EQ(outfits, 6);
  EXPECT_EQ(shoes, 3);
  EXPECT_EQ(hair, 2);
  // The pack's own target names sum as documented too.
  MacroSliders s;
  s.gender = 0.3;
  s.age = 0.6;
  s.muscle = 0.8;
  s.weight = 0.2;
  s.height = 0.1;
  s.proportions = 0.9;
  std::map<std::string, double> sum;
  for (const auto& stem : macro_stems())
    sum[macro_target_group(stem)] += macro_target_weight(stem, s);
  EXPECT_NEAR(sum["height"], 0.8, 1e-9);
}

TEST(MakeHumanPackTest, BodiesStandAtTheSubjectsHeightWithOurJointsWhereOurSkeletonHasThem) {
  const MakeHumanPack& p = pack();
  for (int index : {0, 3, 11}) {
    const Subject subject = random_subject(7, index);
    const MakeHumanLook look = p.random_look(subject, 7);
    const MakeHumanBody body = p.build(look);
    EXPECT_NEAR(body.height_m, subject.height_m, 1e-9);
    // Undressed, all the skin shows: soles to crown is the subject's height.
    MakeHumanLook bare = look;
    bare.outfit = bare.shoes = bare.hair = bare.eyebrows = -1;
    const MakeHumanBody naked = p.build(bare);
    EXPECT_NEAR(height_of(naked), subject.height_m, 0.01) << subject.id;
    double soles = 1e9;
    for (const auto& q : naked.body.mesh().positions)
      soles = std::min(soles, static_cast<double>(q.z()));
    // Rest joints against our skeleton standing at that height (default_bone_lengths): ankle,
    // pelvis, neck and head heights above the soles within 5 cm, knees and hips within 10 cm
    // (MakeHuman's adults have longer shins than our skeleton's 23 % of the height: 3–8 cm
    // higher knees, which MeshBody's stretch to the subject's bones then takes back); the
    // clothes do not move them.
    const BodyPose& rest = body.body.rest_pose();
    const double k = subject.height_m / 1.75;
    const std::vector<std::pair<int, double>> heights{
        {kFootL, 0.07}, {kCalfL, 0.47}, {kThighL, 0.88}, {kPelvis, 0.93},
        {kNeck, 1.50},  {kHead, 1.60},  {kFootR, 0.07},  {kCalfR, 0.47}};
    for (const auto& [joint, h] : heights) {
      const auto j = static_cast<size_t>(joint);
      const bool leg = joint == kCalfL || joint == kCalfR || joint == kThighL;
      EXPECT_NEAR(rest.p_world[j].z() - soles, h * k, leg ? 0.10 : 0.05)
          << subject.id << " " << body_joint_name(joint);
      EXPECT_NEAR((rest.p_world[j] - naked.body.rest_pose().p_world[j]).norm(), 0.0, 1e-6);
    }
    // Left on +y, facing +x (the toes ahead of the ankles).
    EXPECT_GT(rest.p_world[kUpperarmL].y(), rest.p_world[kUpperarmR].y() + 0.2);
    EXPECT_GT(rest.p_world[kBallL].x(), rest.p_world[kFootL].x() + 0.05);
    // Every part worn has its material; skin weights sum to 1.
    EXPECT_GE(body.surface.materials.size(), 4u);
    for (const auto& w : body.body.mesh().skin_weights)
      ASSERT_NEAR(w[0] + w[1] + w[2] + w[3], 1.0f, 1e-4f);
  }
}

std::unique_ptr<SynthGenerator> makehuman_generator(uint64_t seed) {
  pack();  // skips without the pack
  const StereoRig rig =
      load_rig(std::string(EGO3DPOSE_SOURCE_DIR) + "/config/rigs/glasses-kb-1024.yaml");
  SynthConfig c;
  c.frames_per_sequence = 4;
  c.motion_paths.clear();  // procedural motion only
  c.body = "makehuman";
  c.makehuman_pack = kPack.string();
  auto camera = [&](const CameraModel& native) {
    return preproc::ViewPreprocessor(preproc::plan_egocap_crop(native, 256, false),
                                     preproc::PreprocConfig{})
        .output_camera(native);
  };
  return std::make_unique<SynthGenerator>(c, rig, camera(*rig.left), camera(*rig.right), seed);
}

TEST(MakeHumanRender, TheSameSeedRendersTheSameImagesAndTheBodyIsWhereRaysHitIt) {
  const auto a = makehuman_generator(9);
  const auto b = makehuman_generator(9);
  int body_pixels = 0;
  for (int index = 0; index < 3; ++index) {
    const Sequence sa = a->make_sequence(index);
    const Sequence sb = b->make_sequence(index);
    ASSERT_TRUE(sa.makehuman_body);
    const RenderedFrame fa = a->render_frame(sa, 1, true, false);
    const RenderedFrame fb = b->render_frame(sb, 1, true, false);
    EXPECT_EQ(cv::norm(fa.images[0], fb.images[0], cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(fa.images[1], fb.images[1], cv::NORM_INF), 0.0);
    // Every pixel whose ray hits the posed body (through transparent hair) shows it: the tile
    // culling by the capsules loses none of it, hair and clothes included.
    const MakeHumanBody body = pack().build(pack().random_look(sa.subject, 9));
    PosedMesh mesh;
    pose_mesh(body.body, body.surface, 1.0, fa.pose, mesh);
    for (int eye = 0; eye < 2; ++eye) {
      const CameraRays rays_ref(a->render_camera(eye));
      const Eigen::Isometry3d T =
          fa.T_world_from_device *
          (eye == 0 ? a->rig().T_device_from_left : a->rig().T_device_from_right);
      const Eigen::Vector3f origin = T.translation().cast<float>();
      const Eigen::Matrix3f R = T.linear().cast<float>();
      int mismatches = 0;
      for (int y = 0; y < rays_ref.height(); ++y) {
        for (int x = 0; x < rays_ref.width(); ++x) {
          const auto i = static_cast<size_t>(y * rays_ref.width() + x);
          if (rays_ref.radius()[i] < 0.0f) continue;
          TriangleBvh::Hit hit;
          const bool expected = intersect_mesh(mesh, origin, R * rays_ref.rays()[i], 1e-4f, 1e30f,
                                               hit, rays_ref.pixel_angle()[i]);
          const bool shown =
              fa.labels[static_cast<size_t>(eye)].at<uint8_t>(y, x) != kBackgroundLabel;
          mismatches += expected != shown;
          body_pixels += shown;
        }
      }
      EXPECT_EQ(mismatches, 0) << "sequence " << index << " eye " << eye;
    }
  }
  EXPECT_GT(body_pixels, 1000);
  // Another seed dresses the same subject differently.
  const MakeHumanLook l9 = pack().random_look(random_subject(9, 1), 9);
  const MakeHumanLook l10 = pack().random_look(random_subject(9, 1), 10);
  EXPECT_NE(l9.sliders.muscle, l10.sliders.muscle);
}

TEST(MakeHumanRender, MixedBodiesDrawTheMakeHumanShareAfterTheMeshShareAndKeepThePlan) {
  pack();  // skips without the pack
  const StereoRig rig =
      load_rig(std::string(EGO3DPOSE_SOURCE_DIR) + "/config/rigs/glasses-kb-1024.yaml");
  auto camera = [&](const CameraModel& native) {
    return preproc::ViewPreprocessor(preproc::plan_egocap_crop(native, 256, false),
                                     preproc::PreprocConfig{})
        .output_camera(native);
  };
  const std::string body = std::string(EGO3DPOSE_SHARED_DIR) + "/data/body/";
  auto generator = [&](double makehuman_fraction) {
    SynthConfig c;
    c.frames_per_sequence = 4;
    c.motion_paths.clear();
    c.body = "mixed";
    c.mesh_fraction = 0.3;
    c.makehuman_fraction = makehuman_fraction;
    c.body_meshes = {body + "human-male.glb", body + "human-female.glb"};
    c.makehuman_pack = kPack.string();
    return std::make_unique<SynthGenerator>(c, rig, camera(*rig.left), camera(*rig.right), 9);
  };
  const auto two_looks = generator(0.0);
  const auto three_looks = generator(0.4);
  int makehuman = 0, mesh = 0;
  const int sequences = 60;
  for (int index = 0; index < sequences; ++index) {
    const Sequence a = two_looks->make_sequence(index);
    const Sequence b = three_looks->make_sequence(index);
    EXPECT_FALSE(a.makehuman_body);
    // The mesh share and the plan are those without a MakeHuman share; MakeHuman bodies take
    // from the capsules' share only.
    EXPECT_EQ(a.body_mesh, b.body_mesh);
    EXPECT_EQ(a.subject.id, b.subject.id);
    EXPECT_EQ(a.motion_id, b.motion_id);
    if (b.makehuman_body) {
      EXPECT_EQ(b.body_mesh, -1);
    }
    makehuman += b.makehuman_body;
    mesh += b.body_mesh >= 0;
  }
  // Binomial(60, 0.4) and (60, 0.3): far outside these with probability below 0.1 %.
  EXPECT_GT(makehuman, 10);
  EXPECT_LT(makehuman, 38);
  EXPECT_GT(mesh, 6);
  EXPECT_LT(mesh, 32);
}

}  // namespace
}  // namespace ego3dpose::sim
