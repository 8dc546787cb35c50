// The scene randomizer's lighting draws: uniform, or log-uniform where a scene asks.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>

#include "canomap/core/error.hpp"
#include "canomap/generator/scene_config.hpp"
#include "randomizer.hpp"

namespace canomap::generator {
namespace {

namespace fs = std::filesystem;

fs::path writeScene(const std::string& name, const std::string& world, const std::string& lights,
                    const std::string& targets = R"({"min_visible_fraction": 0})") {
  const fs::path file = fs::temp_directory_path() / ("canomap_randomizer_" + name + ".json");
  std::ofstream(file) << R"({"name": ")" << name << R"(", "world": )" << world << R"(, "lights": )" << lights
                      << R"(, "targets": )" << targets << R"(, "clutter": {"count": [0, 0]}})";
  return file;
}

struct Draws {
  std::vector<double> strength, power;
  std::vector<int> targets;  // target instances per frame
};

Draws drawLighting(const SceneConfig& scene, int frames) {
  std::vector<PlaceableModel> targets;
  const TriangleMesh box = primitiveMesh("box");
  targets.push_back(PlaceableModel::make("box", 1, Vertices(box.vertices * 0.1), box.faces));
  const std::vector<PlaceableModel> clutter;
  const Randomizer randomizer(scene, &targets, &clutter, 7);
  Draws d;
  for (int f = 0; f < frames; ++f) {
    const FrameSpec s = randomizer.draw(f);
    d.strength.push_back(s.environment_strength);
    for (const LightSpec& l : s.lights) d.power.push_back(l.power_w);
    d.targets.push_back(int(std::count_if(s.instances.begin(), s.instances.end(), [](const InstanceSpec& i) { return i.target; })));
  }
  return d;
}

double shareBelow(const std::vector<double>& v, double x) {
  return double(std::count_if(v.begin(), v.end(), [&](double a) { return a < x; })) / double(v.size());
}

TEST(Randomizer, LogUniformLightingGivesEachDecadeTheSameShare) {
  const std::string lights_log = R"({"count": [1, 1], "power_w": [1, 100], "power_distribution": "log-uniform"})";
  const SceneConfig log_scene = loadSceneConfig(writeScene("log", R"({"strength": [0.01, 1], "strength_distribution": "log-uniform"})", lights_log).string(), {});
  ASSERT_TRUE(log_scene.environment_strength_log && log_scene.light_power_log);
  const Draws log_draws = drawLighting(log_scene, 2000);
  ASSERT_EQ(log_draws.power.size(), 2000u);
  // log-uniform over two decades: half below the geometric mean, a quarter in each half-decade.
  EXPECT_NEAR(shareBelow(log_draws.strength, 0.1), 0.5, 0.04);
  EXPECT_NEAR(shareBelow(log_draws.strength, std::sqrt(0.1) * 0.1), 0.25, 0.04);
  EXPECT_NEAR(shareBelow(log_draws.power, 10), 0.5, 0.04);
  for (double s : log_draws.strength) EXPECT_TRUE(s >= 0.01 && s <= 1) << s;

  // The same ranges drawn uniformly (the default: older scenes draw the same frames).
  const SceneConfig uniform_scene =
      loadSceneConfig(writeScene("uniform", R"({"strength": [0.01, 1]})", R"({"count": [1, 1], "power_w": [1, 100]})").string(), {});
  ASSERT_FALSE(uniform_scene.environment_strength_log || uniform_scene.light_power_log);
  const Draws uniform_draws = drawLighting(uniform_scene, 2000);
  EXPECT_NEAR(shareBelow(uniform_draws.strength, 0.1), 0.09 / 0.99, 0.03);
  EXPECT_NEAR(shareBelow(uniform_draws.power, 10), 9.0 / 99, 0.03);
}

TEST(Randomizer, LogUniformNeedsAPositiveLowerBoundAndAKnownName) {
  const std::string lights = R"({"count": [1, 1]})";
  try {
    loadSceneConfig(writeScene("zero", R"({"strength": [0, 1], "strength_distribution": "log-uniform"})", lights).string(), {});
    FAIL() << "a log-uniform draw from 0 was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("world.strength"), std::string::npos) << e.what();
  }
  try {
    loadSceneConfig(writeScene("name", R"({"strength": [0.1, 1], "strength_distribution": "logarithmic"})", lights).string(), {});
    FAIL() << "an unknown distribution was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("world.strength_distribution"), std::string::npos) << e.what();
  }
  try {
    loadSceneConfig(writeScene("power", R"({"strength": [0.1, 1]})", R"({"power_w": [0, 10], "power_distribution": "log-uniform"})").string(), {});
    FAIL() << "a log-uniform power from 0 was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("lights.power_w"), std::string::npos) << e.what();
  }
}

TEST(Randomizer, InstanceWeightsSetTheShareOfEachTargetCount) {
  const std::string world = R"({"strength": [0.5, 1]})", lights = R"({"count": [0, 0]})";
  const SceneConfig weighted = loadSceneConfig(
      writeScene("weights", world, lights, R"({"instances": [1, 3], "instance_weights": [7, 0, 3], "min_visible_fraction": 0})").string(), {});
  const Draws d = drawLighting(weighted, 1000);
  const auto share = [&](int n) { return double(std::count(d.targets.begin(), d.targets.end(), n)) / double(d.targets.size()); };
  EXPECT_NEAR(share(1), 0.7, 0.05);
  EXPECT_EQ(share(2), 0.0);
  EXPECT_NEAR(share(3), 0.3, 0.05);

  // Without weights every count is equally likely (older scenes draw the same frames).
  const Draws u = drawLighting(loadSceneConfig(writeScene("noweights", world, lights, R"({"instances": [1, 2], "min_visible_fraction": 0})").string(), {}), 1000);
  EXPECT_NEAR(double(std::count(u.targets.begin(), u.targets.end(), 2)) / 1000.0, 0.5, 0.05);

  for (const char* bad : {R"([7, 3])", R"([1, -1, 1])", R"([0, 0, 0])"}) {
    try {
      loadSceneConfig(writeScene("badweights", world, lights, R"({"instances": [1, 3], "instance_weights": )" + std::string(bad) + "}").string(), {});
      FAIL() << "instance_weights " << bad << " was accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("targets.instance_weights"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace canomap::generator
