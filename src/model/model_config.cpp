#include <cmath>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/enum_names.hpp>
#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/model/model_config.hpp>

namespace ego3dpose::model {

namespace {

constexpr EnumName<Variant> kVariantNames[] = {
    {Variant::kBaseline, "baseline"}, {Variant::kBaselinePH, "b+ph"},
    {Variant::kBaselineSM, "b+sm"},   {Variant::kFull, "full"},
    {Variant::kHeOd, "he+od"},        {Variant::kSmOnly, "sm"},
    {Variant::kEgoGlass, "egoglass"},
};

template <size_t N>
void get_int_array(ConfigReader& reader, const std::string& key, std::array<int, N>& out) {
  if (!reader.has(key)) return;
  std::vector<double> values;
  reader.get(key, values);
  reader.check(values.size() == N, key, "must have " + std::to_string(N) + " elements");
  for (size_t i = 0; i < N; ++i) {
    // Bounded before the cast: converting 2.4e14 to int is undefined behaviour (fuzzing).
    reader.check(values[i] == std::floor(values[i]) && values[i] > 0.0 && values[i] <= 65536.0, key,
                 "element " + std::to_string(i) + " must be an integer from 1 to 65536");
    out[i] = static_cast<int>(values[i]);
  }
}

void positive(int value, const std::string& field) {
  if (value <= 0) {
    throw std::invalid_argument("model config: " + field + " must be positive, got " +
                                std::to_string(value));
  }
}

template <size_t N>
void positive(const std::array<int, N>& values, const std::string& field) {
  for (int v : values)
    positive(v, field);
}

}  // namespace

std::string to_string(Variant variant) {
  return enum_to_name(kVariantNames, variant);
}

Variant variant_from_string(std::string_view name) {
  return enum_from_name(kVariantNames, name, "model variant");
}

VariantParts variant_parts(Variant variant) {
  VariantParts p;
  switch (variant) {
    case Variant::kBaseline:
      p.joint_heatmaps = true;
      p.heatmap_encoder = true;
      break;
    case Variant::kBaselinePH:
      p.joint_heatmaps = p.pe_heatmaps = true;
      p.heatmap_encoder = p.encoder_sees_pe = true;
      break;
    case Variant::kBaselineSM:
      p.joint_heatmaps = true;
      p.heatmap_encoder = true;
      p.stereo_matcher = p.matcher_on_joints = true;
      break;
    case Variant::kFull:
      p.joint_heatmaps = p.pe_heatmaps = true;
      p.heatmap_encoder = p.encoder_sees_pe = true;
      p.stereo_matcher = true;
      break;
    case Variant::kHeOd:
      p.joint_heatmaps = p.pe_heatmaps = true;
      p.heatmap_encoder = p.encoder_sees_pe = true;
      p.orientation_decoder = true;
      break;
    case Variant::kSmOnly:
      p.pe_heatmaps = true;
      p.stereo_matcher = true;
      break;
    case Variant::kEgoGlass:
      p.joint_heatmaps = true;
      p.heatmap_encoder = true;
      p.per_view_heatmap_nets = p.body_part_segmentation = p.end_to_end = true;
      break;
  }
  return p;
}

std::vector<std::string> ModelConfig::preset_names() {
  return {"paper", "lite"};
}

ModelConfig ModelConfig::from_preset(std::string_view name) {
  ModelConfig c;
  if (name == "paper") {
    c.preset = "paper";
    return c;  // the defaults are the released architecture
  }
  if (name == "lite") {
    // Same components, sized for ≤ 33 ms per stereo pair on a 2-core CPU (docs/model.md).
    c.preset = "lite";
    c.shared_heatmap_net = true;
    c.heatmap.trunk_width = 12;
    c.heatmap.keep_unused_fc = false;
    c.heatmap.lateral = {16, 24, 48, 96};
    c.heatmap.up = {24, 32, 48};
    // EgoGlass at the same trunk: laterals keep the trunk's widths, as in the paper's; the
    // body-part branch is kept narrow (it runs only in training).
    c.egoglass.input_lateral = 8;
    c.egoglass.lateral = {12, 12, 24, 48, 96};
    c.egoglass.up = {24, 32, 48};
    c.egoglass.segmentation_up = {16, 8};
    // To S/2 only: on 2 cores the 256² stage made a training step 2.6x as long as the rest of
    // the view's network (docs/model.md).
    c.egoglass.body_part_stages = 1;
    c.autoencoder.conv = {16, 32, 64};
    c.autoencoder.fc = {256, 64};
    c.autoencoder.latent = 20;
    c.autoencoder.matcher_conv = {8, 16, 32};
    c.autoencoder.matcher_fc = {128, 32};
    c.autoencoder.matcher_latent = 10;
    c.autoencoder.matcher_mlp = 32;
    c.autoencoder.pose_hidden = 32;
    return c;
  }
  throw std::invalid_argument("unknown model preset '" + std::string(name) +
                              "' (valid: paper, lite)");
}

void ModelConfig::load(ConfigReader& reader) {
  std::string preset_name = preset;
  reader.get("preset", preset_name);
  try {
    *this = from_preset(preset_name);
  } catch (const std::invalid_argument& e) {
    reader.fail("preset", e.what());
  }
  std::string variant_name = to_string(variant);
  reader.get("variant", variant_name);
  try {
    variant = variant_from_string(variant_name);
  } catch (const std::invalid_argument& e) {
    reader.fail("variant", e.what());
  }
  std::string representation = targets::to_string(pe_representation);
  reader.get("pe_representation", representation);
  try {
    pe_representation = targets::pe_representation_from_string(representation);
  } catch (const std::invalid_argument& e) {
    reader.fail("pe_representation", e.what());
  }
  reader.get("joint_set", joint_set);
  try {
    (void)skeleton_by_name(joint_set);
  } catch (const std::exception& e) {
    reader.fail("joint_set", e.what());
  }
  reader.get("image_size", image_size);
  reader.check(image_size > 0 && image_size % 32 == 0, "image_size",
               "must be a positive multiple of 32");
  reader.get("shared_heatmap_net", shared_heatmap_net);
  // EgoGlass has a network per view by definition (the lite preset shares one otherwise).
  if (variant_parts(variant).per_view_heatmap_nets) shared_heatmap_net = false;

  ConfigReader h = reader.child("heatmap");
  h.get("trunk_width", heatmap.trunk_width);
  h.check(heatmap.trunk_width > 0, "trunk_width", "must be positive");
  h.get("keep_unused_fc", heatmap.keep_unused_fc);
  get_int_array(h, "lateral", heatmap.lateral);
  get_int_array(h, "up", heatmap.up);
  h.get("decoder_batchnorm", heatmap.decoder_batchnorm);
  h.get("subpixel_targets", heatmap.subpixel_targets);

  ConfigReader e = reader.child("egoglass");
  e.get("input_lateral", egoglass.input_lateral);
  e.check(egoglass.input_lateral > 0, "input_lateral", "must be positive");
  get_int_array(e, "lateral", egoglass.lateral);
  get_int_array(e, "up", egoglass.up);
  get_int_array(e, "segmentation_up", egoglass.segmentation_up);
  e.get("body_part_stages", egoglass.body_part_stages);
  e.check(egoglass.body_part_stages >= 0 && egoglass.body_part_stages <= 2, "body_part_stages",
          "must be 0, 1 or 2");

  ConfigReader a = reader.child("autoencoder");
  get_int_array(a, "conv", autoencoder.conv);
  get_int_array(a, "fc", autoencoder.fc);
  a.get("latent", autoencoder.latent);
  get_int_array(a, "matcher_conv", autoencoder.matcher_conv);
  get_int_array(a, "matcher_fc", autoencoder.matcher_fc);
  a.get("matcher_latent", autoencoder.matcher_latent);
  a.get("matcher_mlp", autoencoder.matcher_mlp);
  a.get("pose_hidden", autoencoder.pose_hidden);
  for (const char* key : {"latent", "matcher_latent", "matcher_mlp", "pose_hidden"}) {
    int v = 0;
    a.get(key, v);
    a.check(!a.has(key) || v > 0, key, "must be positive");
  }

  ConfigReader g = reader.child("lifter");
  g.get("enabled", lifter.enabled);
  g.get("hidden", lifter.hidden);
  g.check(lifter.hidden > 0, "hidden", "must be positive");
  g.get("blocks", lifter.blocks);
  g.check(lifter.blocks >= 0, "blocks", "must not be negative");
  g.get("dropout", lifter.dropout);
  g.check(lifter.dropout >= 0.0 && lifter.dropout < 1.0, "dropout", "must be in [0, 1)");
  g.get("members", lifter.members);
  g.check(lifter.members >= 1 && lifter.members <= 16, "members", "must be in [1, 16]");
  g.get("peak_window", lifter.peak_window);
  g.check(lifter.peak_window >= 0 && lifter.peak_window <= 8, "peak_window", "must be in [0, 8]");
  g.get("ray_grid", lifter.ray_grid);
  g.check(lifter.ray_grid >= 2, "ray_grid", "must be at least 2");
  g.get("mirror_average", lifter.mirror_average);
  g.get("history", lifter.history);
  g.check(lifter.history >= 0 && lifter.history <= 64, "history", "must be in [0, 64]");
  g.get("history_interval_s", lifter.history_interval_s);
  g.check(lifter.history_interval_s > 0.0 && lifter.history_interval_s <= 10.0,
          "history_interval_s", "must be in (0, 10] seconds");
  g.get("gravity_input", lifter.gravity_input);
  g.get("height_input", lifter.height_input);
  g.get("gravity_frame", lifter.gravity_frame);
  g.check(!lifter.gravity_frame || lifter.gravity_input, "gravity_frame",
          "needs gravity_input: true (the frame is made from down)");
  g.check(!lifter.mirror_average || variant_parts(variant).joint_heatmaps, "mirror_average",
          "averages joint heatmaps; variant '" + to_string(variant) + "' has none");
  g.check(
      !lifter.enabled || variant_parts(variant).joint_heatmaps, "enabled",
      "the geometric lifter reads joint heatmaps; variant '" + to_string(variant) + "' has none");

  ConfigReader n = reader.child("normalisation");
  n.get("image_mean", normalisation.image_mean);
  n.get("image_std", normalisation.image_std);
  for (float s : normalisation.image_std)
    n.check(s > 0.0F, "image_std", "must be positive");
  n.get("pose_unit_m", normalisation.pose_unit_m);
  n.check(normalisation.pose_unit_m > 0.0, "pose_unit_m", "must be positive");
}

void ModelConfig::validate() const {
  (void)variant_from_string(to_string(variant));
  (void)skeleton();
  if (image_size <= 0 || image_size % 32 != 0) {
    throw std::invalid_argument("model config: image_size must be a positive multiple of 32");
  }
  positive(heatmap.trunk_width, "heatmap.trunk_width");
  positive(heatmap.lateral, "heatmap.lateral");
  positive(heatmap.up, "heatmap.up");
  positive(egoglass.input_lateral, "egoglass.input_lateral");
  positive(egoglass.lateral, "egoglass.lateral");
  positive(egoglass.up, "egoglass.up");
  positive(egoglass.segmentation_up, "egoglass.segmentation_up");
  if (egoglass.body_part_stages < 0 || egoglass.body_part_stages > 2) {
    throw std::invalid_argument("model config: egoglass.body_part_stages must be 0, 1 or 2");
  }
  positive(autoencoder.conv, "autoencoder.conv");
  positive(autoencoder.fc, "autoencoder.fc");
  positive(autoencoder.matcher_conv, "autoencoder.matcher_conv");
  positive(autoencoder.matcher_fc, "autoencoder.matcher_fc");
  positive(autoencoder.latent, "autoencoder.latent");
  positive(autoencoder.matcher_latent, "autoencoder.matcher_latent");
  positive(autoencoder.matcher_mlp, "autoencoder.matcher_mlp");
  positive(autoencoder.pose_hidden, "autoencoder.pose_hidden");
  positive(lifter.hidden, "lifter.hidden");
  if (lifter.enabled && !variant_parts(variant).joint_heatmaps) {
    throw std::invalid_argument("model config: lifter.enabled needs a variant with joint heatmaps");
  }
}

std::string ModelConfig::to_json() const {
  nlohmann::json j;
  j["preset"] = preset;
  j["variant"] = to_string(variant);
  j["pe_representation"] = targets::to_string(pe_representation);
  j["joint_set"] = joint_set;
  j["image_size"] = image_size;
  j["shared_heatmap_net"] = shared_heatmap_net;
  j["heatmap"] = {{"trunk_width", heatmap.trunk_width},
                  {"keep_unused_fc", heatmap.keep_unused_fc},
                  {"lateral", heatmap.lateral},
                  {"up", heatmap.up},
                  {"decoder_batchnorm", heatmap.decoder_batchnorm},
                  {"subpixel_targets", heatmap.subpixel_targets}};
  j["egoglass"] = {{"input_lateral", egoglass.input_lateral},
                   {"lateral", egoglass.lateral},
                   {"up", egoglass.up},
                   {"segmentation_up", egoglass.segmentation_up},
                   {"body_part_stages", egoglass.body_part_stages}};
  j["autoencoder"] = {{"conv", autoencoder.conv},
                      {"fc", autoencoder.fc},
                      {"latent", autoencoder.latent},
                      {"matcher_conv", autoencoder.matcher_conv},
                      {"matcher_fc", autoencoder.matcher_fc},
                      {"matcher_latent", autoencoder.matcher_latent},
                      {"matcher_mlp", autoencoder.matcher_mlp},
                      {"pose_hidden", autoencoder.pose_hidden}};
  j["lifter"] = {{"enabled", lifter.enabled},
                 {"hidden", lifter.hidden},
                 {"blocks", lifter.blocks},
                 {"dropout", lifter.dropout},
                 {"members", lifter.members},
                 {"peak_window", lifter.peak_window},
                 {"ray_grid", lifter.ray_grid},
                 {"mirror_average", lifter.mirror_average},
                 {"history", lifter.history},
                 {"history_interval_s", lifter.history_interval_s},
                 {"gravity_input", lifter.gravity_input},
                 {"height_input", lifter.height_input},
                 {"gravity_frame", lifter.gravity_frame}};
  j["normalisation"] = {{"image_mean", normalisation.image_mean},
                        {"image_std", normalisation.image_std},
                        {"pose_unit_m", normalisation.pose_unit_m}};
  return j.dump(2);
}

const Skeleton& ModelConfig::skeleton() const {
  return skeleton_by_name(joint_set);
}
int ModelConfig::num_joints() const {
  return skeleton().num_joints();
}
int ModelConfig::num_heatmaps() const {
  return static_cast<int>(skeleton().heatmap_joints().size());
}
int ModelConfig::num_limbs() const {
  return skeleton().num_limbs();
}

namespace {

double sq(double x) {
  return x * x;
}

// One ResNet-18 view at side `s`, base width `w`.
double resnet_macs(double s, double w) {
  double m = sq(s / 2) * w * 3 * 49;  // conv1
  m += 4 * sq(s / 4) * w * w * 9;     // layer1
  double in = w;
  double side = s / 4;
  for (int stage = 0; stage < 3; ++stage) {  // layer2..layer4: stride 2, doubling width
    side /= 2;
    const double out = in * 2;
    m += sq(side) * (out * in * 9 + 3 * out * out * 9 + out * in);
    in = out;
  }
  return m;
}

double heatmap_net_macs(const ModelConfig& c, double channels_per_view) {
  const double s = c.image_size;
  const double w = c.heatmap.trunk_width;
  const double h = s / 4;
  const auto& l = c.heatmap.lateral;
  const auto& u = c.heatmap.up;
  double m = 2 * resnet_macs(s, w);
  m += sq(h) * l[0] * 2 * w + sq(h / 2) * l[1] * 4 * w + sq(h / 4) * l[2] * 8 * w +
       sq(h / 8) * l[3] * 16 * w;
  m += sq(h / 4) * u[2] * (l[3] + l[2]) * 9;
  m += sq(h / 2) * u[1] * (u[2] + l[1]) * 9;
  m += sq(h) * u[0] * (u[1] + l[0]) * 9;
  m += sq(h) * 2 * channels_per_view * u[0];
  return m;
}

// One EgoGlass view (reference §5.5); the body-part branch with `segmentation`.
double egoglass_net_macs(const ModelConfig& c, bool segmentation) {
  const double s = c.image_size;
  const double w = c.heatmap.trunk_width;
  const double h = s / 4;
  const EgoGlassNetConfig& g = c.egoglass;
  const auto& l = g.lateral;
  const auto& u = g.up;
  double m = resnet_macs(s, w);
  m += sq(h) * l[1] * w + sq(h / 2) * l[2] * 2 * w + sq(h / 4) * l[3] * 4 * w +
       sq(h / 8) * l[4] * 8 * w;
  m += sq(h / 4) * u[2] * (l[4] + l[3]) * 9;
  m += sq(h / 2) * u[1] * (u[2] + l[2]) * 9;
  m += sq(h) * u[0] * (u[1] + l[1]) * 9;
  m += sq(h) * c.num_heatmaps() * u[0];
  if (segmentation) {
    const auto& su = g.segmentation_up;
    double head_in = u[0];
    if (g.body_part_stages >= 1) {
      m += sq(s / 2) * l[0] * w + sq(s / 2) * su[0] * (u[0] + l[0]) * 9;
      head_in = su[0];
    }
    if (g.body_part_stages >= 2) {
      m += sq(s) * g.input_lateral * 3 + sq(s) * su[1] * (su[0] + g.input_lateral) * 9;
      head_in = su[1];
    }
    m += sq(c.body_part_size()) * static_cast<double>(targets::kBodyParts) * head_in;
  }
  return m;
}

// convBlock ×3 + fcBlock ×3 on an h×h input.
double encoder_macs(double in, double h, const std::array<int, 3>& conv,
                    const std::array<int, 2>& fc, double out) {
  double m = sq(h / 2) * conv[0] * in * 16 + sq(h / 4) * conv[1] * conv[0] * 16 +
             sq(h / 8) * conv[2] * conv[1] * 16;
  m += conv[2] * sq(h / 8) * fc[0] + double(fc[0]) * fc[1] + fc[1] * out;
  return m;
}

double mlp_macs(double in, double hidden, double out) {
  return in * hidden + hidden * hidden + hidden * out;
}

// Stage 1 run once (mirror averaging runs it twice).
double stage1_macs_once(const ModelConfig& c, bool segmentation = false) {
  const VariantParts p = variant_parts(c.variant);
  const double nh = c.num_heatmaps();
  const double npe = c.num_pe_maps();
  if (p.per_view_heatmap_nets) return 2 * egoglass_net_macs(c, segmentation);
  if (c.shared_heatmap_net) {
    return heatmap_net_macs(c, (p.joint_heatmaps ? nh : 0) + (p.pe_heatmaps ? npe : 0));
  }
  double m = 0;
  if (p.joint_heatmaps) m += heatmap_net_macs(c, nh);
  if (p.pe_heatmaps) m += heatmap_net_macs(c, npe);
  return m;
}

}  // namespace

double stage1_macs(const ModelConfig& c) {
  // Mirror averaging runs stage 1 on the pair and on its mirror image.
  return (c.lifter.mirror_average ? 2.0 : 1.0) * stage1_macs_once(c);
}

double forward_macs(const ModelConfig& c, bool reconstruct) {
  const VariantParts p = variant_parts(c.variant);
  const double nh = c.num_heatmaps();
  const double nl = c.num_limbs();
  const double npe = c.num_pe_maps();
  const double h = c.heatmap_size();
  const AutoencoderConfig& a = c.autoencoder;
  double m = stage1_macs(c);
  if (reconstruct && p.body_part_segmentation) m += stage1_macs_once(c, true) - stage1_macs_once(c);
  if (c.lifter.enabled) {
    const double hidden = c.lifter.hidden;
    return m + c.lifter.members *
                   ((lifter_features_per_joint() * nh * (1.0 + c.lifter.history) +
                     lifter_context_features(c.lifter)) *
                        hidden +
                    2.0 * c.lifter.blocks * hidden * hidden + hidden * 3 * c.num_joints());
  }
  double pose_in = 0;
  if (p.heatmap_encoder) {
    const double in = 2 * nh + (p.encoder_sees_pe ? 2 * npe : 0);
    m += encoder_macs(in, h, a.conv, a.fc, a.latent);
    pose_in += a.latent;
    if (reconstruct) {
      m += double(a.latent) * a.fc[1] + double(a.fc[1]) * a.fc[0] +
           double(a.fc[0]) * a.conv[2] * sq(h / 8);
      m += sq(h / 8) * a.conv[2] * a.conv[1] * 16 + sq(h / 4) * a.conv[1] * a.conv[0] * 16 +
           sq(h / 2) * a.conv[0] * in * 16;
    }
  }
  if (p.stereo_matcher) {
    const double matcher_in = p.matcher_on_joints ? 4 : 2 * c.pe_maps_per_limb();
    m += nl * (encoder_macs(matcher_in, h, a.matcher_conv, a.matcher_fc, a.matcher_latent) +
               mlp_macs(a.matcher_latent, a.matcher_mlp, 3));
    pose_in += 3 * nl;
  }
  if (p.orientation_decoder) {
    m += encoder_macs(2 * npe, h, a.matcher_conv, a.matcher_fc, a.matcher_latent * nl) +
         mlp_macs(a.matcher_latent * nl, a.matcher_mlp * 4, 3 * nl);
    pose_in += 3 * nl;
  }
  m += mlp_macs(pose_in, a.pose_hidden, 3 * c.num_joints());
  return m;
}

}  // namespace ego3dpose::model
