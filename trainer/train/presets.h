// Named sets of training settings (`kestrel train --preset NAME`, `kestrel experiments --budget
// NAME`): a layer between TrainConfig's defaults and a config file or the flags, so every key a
// preset sets can still be given, and config.json lists the values a run used like any others.
// No libtorch.
#ifndef KESTREL_TRAINER_TRAIN_PRESETS_H_
#define KESTREL_TRAINER_TRAIN_PRESETS_H_

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace kestrel::train {

// The keys (train_config.h) of preset `name`. Throws std::invalid_argument naming the presets
// for an unknown name.
nlohmann::json PresetSettings(const std::string& name);

// Every preset's name, and one line each on what it is for.
std::vector<std::string> PresetNames();
std::string PresetSummary(const std::string& name);

}  // namespace kestrel::train

#endif  // KESTREL_TRAINER_TRAIN_PRESETS_H_
