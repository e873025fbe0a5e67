#include "trainer/train/presets.h"

#include <stdexcept>

namespace kestrel::train {
namespace {

struct Preset {
  const char* name;
  const char* summary;
  const char* settings;  // JSON: keys of train_config.h
};

// docs/training.md ("Presets") has the measurements behind each value.
constexpr Preset kPresets[] = {
    {"cpu",
     "GoogLeNet width 0.25 at 96 x 96 from random weights, sized so that ~450 training frames converge within 20 "
     "minutes on 2 cores: cosine schedule with warm-up, 4 windows per step, validation on the last 10% of each "
     "training recording, best.pt (the latest epoch within one standard error of the lowest validation score)",
     R"({"input_width": 96, "input_height": 96, "width_multiplier": 0.25,
         "batch_size": 4, "epochs": 150, "learning_rate": 2e-3,
         "lr_schedule": "cosine", "lr_warmup_steps": 50, "lr_final_ratio": 0.01,
         "val_fraction": 0.1, "val_selection": "within-error"})"},
};

const Preset& Find(const std::string& name) {
  for (const Preset& p : kPresets) {
    if (name == p.name) return p;
  }
  std::string names;
  for (const Preset& p : kPresets) names += std::string(names.empty() ? "" : ", ") + p.name;
  throw std::invalid_argument("unknown preset '" + name + "' (" + names + ")");
}

}  // namespace

nlohmann::json PresetSettings(const std::string& name) { return nlohmann::json::parse(Find(name).settings); }

std::vector<std::string> PresetNames() {
  std::vector<std::string> names;
  for (const Preset& p : kPresets) names.emplace_back(p.name);
  return names;
}

std::string PresetSummary(const std::string& name) { return Find(name).summary; }

}  // namespace kestrel::train
