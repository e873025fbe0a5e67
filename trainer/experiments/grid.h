// The experiment grids of `kestrel experiments`: the paper's ablation tables as data, the
// budgets they are trained with, and the training configuration of each run. No libtorch.
//
// A table holds groups of rows; the first row of a group is the reference its improvements are
// measured against. Rows name a Variant (input mode, rotation augmentation, head, sequence
// length); identical variants in several tables are one run per seed. A row may instead take
// "the LSTM length that did best in table T" (Row::best_length_of), known once table T's
// first-seed runs are done.
//
// Fair sequence lengths: every run sees each training frame once per epoch (the LSTM's windows
// of L frames start every L frames: sequence_stride = L), and every optimiser step sees the
// same number of frames (Budget::frames_per_batch, i.e. frames_per_batch / L windows). So all
// lengths get the same frames per epoch, the same steps per epoch and the same epochs; only
// the grouping of frames into windows differs.
#ifndef KESTREL_TRAINER_EXPERIMENTS_GRID_H_
#define KESTREL_TRAINER_EXPERIMENTS_GRID_H_

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "trainer/data/input_config.h"
#include "trainer/model/head_kind.h"
#include "trainer/train/train_config.h"

namespace kestrel::experiments {

// One configuration of the ablations, before the seed.
struct Variant {
  data::InputResize view = data::InputResize::kCrop;
  bool rotation = false;  // rotation augmentation (Budget::rotation_deg)
  model::HeadKind head = model::HeadKind::kFc;
  int sequence_length = 1;  // LSTM head only
  // Beyond the paper (issue 17): the rotated copy also pans and tilts the camera
  // (Budget::pan_deg, tilt_deg; needs intrinsics), and depth-synthesized views from a moved
  // camera (Budget::views ...; needs depth). A run with views trains fewer epochs so that it
  // takes as many steps as the same row without them (RunConfig).
  bool turn_3d = false;
  bool depth_views = false;
  // With depth_views: the views come from a camera moved further (Budget::fixated_views) that first
  // turns to look at what the frame's centre saw (train::TrainConfig::view_fixate).
  bool fixated = false;

  // "crop-fc", "whole-fc-rot", "whole-lstm10", "whole-lstm10-rot", "whole-lstm20-rot-3d-views",
  // "whole-lstm20-rot-fixated-views".
  std::string Name() const;
  // "centre crop, FC", "whole view, LSTM L=10, rotation".
  std::string Description() const;
  bool operator==(const Variant& other) const { return Name() == other.Name(); }
};

struct Row {
  Variant variant;
  // Not empty: the sequence length is the one whose LSTM row did best in the table of this id
  // (lowest position error + orientation error, each relative to that table's reference row),
  // on the first seed.
  std::string best_length_of;
  // Headline rows (and the winner of a table with search_length) are trained with every seed;
  // the others with the first seed only.
  bool headline = false;
};

struct Group {
  std::string label;      // "centre crop", "" for a table of one group
  std::vector<Row> rows;  // rows[0] is the reference of the group's improvements
};

struct Table {
  std::string id;     // "table1"
  std::string title;  // "Centre crop vs whole field of view"
  std::string paper;  // what the paper's table shows, one line
  std::vector<Group> groups;
  // Its LSTM rows compete for the best sequence length; the winner runs with every seed.
  bool search_length = false;
};

struct Grid {
  std::string name;
  std::vector<Table> tables;  // the last row of the last table is the final model (export, int8)
};

// "paper": the paper's tables 1-5 (the three changes, alone and together).
// "views": the paper's final configuration (whole view, rotation, LSTM L = 20) against the same
// with 3-D rotations, with depth views, with both, and with fixated depth views alone and with
// the 3-D rotations (issue 17; docs/augmentation.md).
// "smoke": PoseNet vs the three changes together (LSTM L=2), for tests of the pipeline.
// Throws std::invalid_argument for another name.
Grid MakeGrid(const std::string& name);

struct Budget {
  std::string name;
  int input_size = 224;  // square network input
  double width_multiplier = 1.0;
  int epochs = 30;
  int frames_per_batch = 20;  // every sequence length must divide it
  double learning_rate = 1e-4;
  double rotation_deg = 20;  // the paper's
  double pan_deg = 15;       // Variant::turn_3d
  double tilt_deg = 10;
  // Variant::depth_views: views per window and epoch, their camera's largest move and turn.
  struct Views {
    int count = 1;
    double translation_m = 0.3;
    double rotation_deg = 5;
  };
  Views views;
  Views fixated_views{2, 0.5, 10};  // Variant::fixated: views that turn back to the frame's content
  int calibration_frames = 200;
  int golden_frames = 8;
  // Not empty: the run configs start from this preset (train/presets.h: schedule, validation
  // split, ...) before the budget's own fields.
  std::string preset;
  std::string rationale;  // why these numbers, one paragraph for the report
};

// "small" (2 cores, within 2 hours per dataset), "cpu" (the `cpu` preset: converged runs of
// up to 20 minutes each on 2 cores), "full" (the real network for a machine with time),
// "smoke" (tests). Throws std::invalid_argument for another name.
Budget MakeBudget(const std::string& name);
nlohmann::json ToJson(const Budget& budget);

// What a run takes from the command line rather than from the grid.
struct RunEnvironment {
  std::string data;
  int threads = 0;  // 0: every core
  int workers = 1;
  std::string pretrained;  // ImageNet backbone for every run, or none
};

// The training configuration of `variant` with `seed` under `budget`. Crop rows train on centred
// crops (the paper's Table 1 baseline). Throws
// std::invalid_argument when the budget's frames_per_batch is not a multiple of the length.
train::TrainConfig RunConfig(const Variant& variant, const Budget& budget, uint64_t seed, const RunEnvironment& env);

// "whole-lstm10-rot-s2".
std::string RunName(const Variant& variant, uint64_t seed);

// The `kestrel train` command line that trains the same run by hand.
std::string TrainCommand(const train::TrainConfig& config, const std::string& run_dir);

}  // namespace kestrel::experiments

#endif  // KESTREL_TRAINER_EXPERIMENTS_GRID_H_
