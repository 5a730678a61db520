#include <ego3dpose/core/config_reader.hpp>

#include <gtest/gtest.h>
#include <spdlog/sinks/ringbuffer_sink.h>

#include <ego3dpose/core/logging.hpp>

#include "support/temp_dir.hpp"

namespace ego3dpose {
namespace {

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

struct Section {
  int size = 256;
  double rate = 30.0;
  std::string name = "default";
  bool enabled = false;
  void load(ConfigReader& r) {
    r.get("size", size);
    r.get("rate", rate);
    r.get("name", name);
    r.get("enabled", enabled);
  }
};

TEST(ConfigReader, ReadsTypedValuesAndKeepsDefaults) {
  auto r = ConfigReader::from_string("section:\n  size: 128\n  enabled: true\n", "test.yaml");
  Section s;
  auto child = r.child("section");
  s.load(child);
  EXPECT_EQ(s.size, 128);
  EXPECT_TRUE(s.enabled);
  EXPECT_EQ(s.name, "default");
  EXPECT_DOUBLE_EQ(s.rate, 30.0);
  EXPECT_TRUE(r.unknown_keys().empty());
}

TEST(ConfigReader, MissingFileNamesThePath) {
  const std::string msg = error_of([] { ConfigReader::from_file("/nonexistent/ego3dpose.yaml"); });
  EXPECT_NE(msg.find("/nonexistent/ego3dpose.yaml"), std::string::npos) << msg;
  EXPECT_NE(msg.find("cannot open"), std::string::npos) << msg;
}

TEST(ConfigReader, WrongTypeNamesFileLineKeyAndValue) {
  test::TempDir dir;
  const auto path = dir.write("bad.yaml", "# comment\nsection:\n  size: big\n");
  const std::string msg = error_of([&] {
    auto r = ConfigReader::from_file(path);
    auto child = r.child("section");
    Section s;
    s.load(child);
  });
  EXPECT_NE(msg.find(path + ":3"), std::string::npos) << msg;
  EXPECT_NE(msg.find("section.size must be an integer, got 'big'"), std::string::npos) << msg;
}

TEST(ConfigReader, SyntaxErrorsGiveTheLine) {
  const std::string msg =
      error_of([] { ConfigReader::from_string("a: 1\nb: [1, 2\nc: 3\n", "broken.yaml"); });
  EXPECT_NE(msg.find("broken.yaml:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("not valid YAML"), std::string::npos) << msg;
}

TEST(ConfigReader, RequiredKeysAndChecks) {
  auto r = ConfigReader::from_string("queue:\n  depth: -1\n", "c.yaml");
  auto q = r.child("queue");
  int depth = 0;
  q.get("depth", depth);
  const std::string check = error_of([&] { q.check(depth > 0, "depth", "must be positive"); });
  EXPECT_NE(check.find("queue.depth must be positive"), std::string::npos) << check;
  std::string model;
  const std::string missing = error_of([&] { q.require("model", model); });
  EXPECT_NE(missing.find("queue.model is required but missing"), std::string::npos) << missing;
  const std::string not_map = error_of([] {
    auto rr = ConfigReader::from_string("queue: 3\n", "c.yaml");
    rr.child("queue");
  });
  EXPECT_NE(not_map.find("queue must be a mapping"), std::string::npos) << not_map;
}

TEST(ConfigReader, ReportsUnknownKeysWithTheirPath) {
  auto r = ConfigReader::from_string(
      "section:\n  size: 1\n  szie: 2\n  extra:\n    deep: 1\ntypo_section:\n  a: 1\n", "u.yaml");
  Section s;
  auto child = r.child("section");
  s.load(child);
  const auto unknown = r.unknown_keys();
  EXPECT_EQ(unknown, (std::vector<std::string>{"section.szie", "section.extra", "typo_section"}));
  // The warning names the file and the key, so a typo is found from the log alone.
  auto sink = std::make_shared<spdlog::sinks::ringbuffer_sink_mt>(8);
  auto logger = log::get("config");
  logger->sinks().push_back(sink);
  r.warn_unknown_keys();
  logger->sinks().pop_back();
  const auto lines = sink->last_formatted();
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_NE(lines[0].find("u.yaml: unknown key 'section.szie'"), std::string::npos) << lines[0];
}

TEST(ConfigReader, ListsAndMaps) {
  auto r = ConfigReader::from_string(
      "mean: [0.1, 0.2, 0.3]\nbad: [1, x]\nlevels: {capture: debug}\n", "l.yaml");
  std::array<float, 3> mean{};
  r.get("mean", mean);
  EXPECT_FLOAT_EQ(mean[2], 0.3f);
  std::vector<double> bad;
  EXPECT_NE(error_of([&] { r.get("bad", bad); }).find("bad element 1 must be a number"),
            std::string::npos);
  std::map<std::string, std::string> levels;
  r.get("levels", levels);
  EXPECT_EQ(levels.at("capture"), "debug");
  EXPECT_TRUE(r.unknown_keys().empty());
}

TEST(LoggingConfig, RejectsUnknownLevels) {
  auto r = ConfigReader::from_string("logging:\n  level: loud\n", "log.yaml");
  LoggingConfig config;
  auto child = r.child("logging");
  const std::string msg = error_of([&] { config.load(child); });
  EXPECT_NE(msg.find("logging.level is not a level: 'loud'"), std::string::npos) << msg;
}

TEST(Logging, ModulesGetNamedLoggersWithConfiguredLevels) {
  LoggingConfig config;
  config.level = "warn";
  config.modules["testmod"] = "debug";
  log::configure(config);
  EXPECT_EQ(log::get("testmod")->level(), spdlog::level::debug);
  EXPECT_EQ(log::get("othermod")->level(), spdlog::level::warn);
  EXPECT_EQ(log::get("testmod").get(), log::get("testmod").get());
}

}  // namespace
}  // namespace ego3dpose

namespace ego3dpose {
namespace {

TEST(ConfigReader, CommandLineOverridesReplaceAndAddKeys) {
  test::TempDir dir;
  const auto path = dir.write("c.yaml", "publish:\n  tcp_port: 7450\n  bind_address: 127.0.0.1\n");
  auto r = ConfigReader::from_file(
      path, {{"publish.tcp_port", "9000"}, {"capture.source", "synthetic"}, {"level", "debug"}});
  auto publish = r.child("publish");
  int port = 0;
  std::string bind;
  publish.get("tcp_port", port);
  publish.get("bind_address", bind);
  EXPECT_EQ(port, 9000);
  EXPECT_EQ(bind, "127.0.0.1");
  std::string source;
  r.child("capture").get("source", source);
  EXPECT_EQ(source, "synthetic");
  std::string level;
  r.get("level", level);
  EXPECT_EQ(level, "debug");
  EXPECT_NE(r.source().find("command-line overrides"), std::string::npos);
}

TEST(ConfigReader, BadOverridesAreNamed) {
  test::TempDir dir;
  const auto path = dir.write("c.yaml", "publish:\n  tcp_port: 7450\n");
  try {
    ConfigReader::from_file(path, {{"publish.tcp_port.deeper", "1"}});
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("publish.tcp_port.deeper"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ConfigReader::from_file(path, {{"a..b", "1"}}), ConfigError);
}

TEST(ConfigReader, OverridesApplyToTextToo) {
  // A command's own options as a document, with --set on top (`ego3dpose eval`).
  auto r = ConfigReader::from_string("data: {root: /a, split: test}\n", "eval options",
                                     {{"data.split", "train"}, {"batch", "4"}});
  std::string root, split;
  r.child("data").get("root", root);
  r.child("data").get("split", split);
  int batch = 0;
  r.get("batch", batch);
  EXPECT_EQ(root, "/a");
  EXPECT_EQ(split, "train");
  EXPECT_EQ(batch, 4);
  EXPECT_NE(r.source().find("eval options (with command-line overrides)"), std::string::npos);
  EXPECT_THROW(ConfigReader::from_string("data: 1\n", "x", {{"data.root", "/a"}}), ConfigError);
}

}  // namespace
}  // namespace ego3dpose

namespace ego3dpose {
namespace {

// Found by fuzz_config: a YAML key that is a list made unknown_keys() throw a yaml-cpp exception.
TEST(ConfigReader, NonScalarKeysAreConfigErrors) {
  auto r = ConfigReader::from_string("? [a]\n: 1\n", "k.yaml");
  try {
    r.unknown_keys();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("a key must be a plain string"), std::string::npos);
  }
}

}  // namespace
}  // namespace ego3dpose
