#include "trainer/experiments/grid.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "trainer/train/presets.h"

namespace kestrel::experiments {
namespace {

using data::InputResize;
using model::HeadKind;

Variant Fc(InputResize view, bool rotation = false) { return {view, rotation, HeadKind::kFc, 1}; }
Variant Lstm(InputResize view, int length, bool rotation = false) { return {view, rotation, HeadKind::kLstm, length}; }

Row Headline(const Variant& v) { return {v, "", true}; }
Row Plain(const Variant& v) { return {v, "", false}; }
// The LSTM length that did best in `table`, every seed.
Row BestOf(const std::string& table, InputResize view, bool rotation) { return {Lstm(view, 1, rotation), table, true}; }

// Table 3 / 4: the FC head against the LSTM head with L = 1, 5, 10, 20.
Table LengthTable(const std::string& id, InputResize view) {
  const bool crop = view == InputResize::kCrop;
  Table t{id,
          std::string("FC head vs LSTM head, ") + (crop ? "centre crop" : "whole view"),
          std::string("paper table ") + (crop ? "3" : "4") +
              ": PoseNet's FC 2048 replaced by two LSTM cells of 64 units over 1, 5, 10, 20 frames" +
              (crop ? " (centre crop)" : " (whole field of view)"),
          {{"", {Headline(Fc(view))}}},
          true};
  for (int length : {1, 5, 10, 20}) t.groups[0].rows.push_back(Plain(Lstm(view, length)));
  return t;
}

Grid PaperGrid() {
  const InputResize crop = InputResize::kCrop, whole = InputResize::kWholeView;
  Grid grid{"paper", {}};
  grid.tables.push_back({"table1",
                         "Centre crop vs whole field of view",
                         "paper table 1: PoseNet on a 224 centre crop of the shorter side at 256 vs the whole "
                         "frame resized to 224 x 224",
                         {{"", {Headline(Fc(crop)), Headline(Fc(whole))}}}});
  grid.tables.push_back({"table2",
                         "Rotation augmentation",
                         "paper table 2: every training image once more rotated by U(-20, 20) degrees, the "
                         "orientation label rolled to match, with the crop and with the whole view",
                         {{"centre crop", {Headline(Fc(crop)), Headline(Fc(crop, true))}},
                          {"whole view", {Headline(Fc(whole)), Headline(Fc(whole, true))}}}});
  grid.tables.push_back(LengthTable("table3", crop));
  grid.tables.push_back(LengthTable("table4", whole));
  grid.tables.push_back({"table5",
                         "All three together",
                         "paper table 5: whole view + rotation augmentation + LSTM head against PoseNet",
                         {{"",
                           {Headline(Fc(crop)), Headline(Fc(whole)), Headline(Fc(whole, true)),
                            BestOf("table4", whole, false), BestOf("table4", whole, true)}}}});
  return grid;
}

Grid ViewsGrid() {
  const Variant paper = Lstm(InputResize::kWholeView, 20, /*rotation=*/true);
  Variant turned = paper, viewed = paper, both = paper, fixated = paper, turned_fixated = paper;
  turned.turn_3d = true;
  viewed.depth_views = true;
  both.turn_3d = both.depth_views = true;
  fixated.depth_views = fixated.fixated = true;
  turned_fixated.turn_3d = turned_fixated.depth_views = turned_fixated.fixated = true;
  Grid grid{"views", {}};
  grid.tables.push_back(
      {"views",
       "New views: 3-D rotations and depth-synthesized views",
       "beyond the paper: its final configuration (whole view, rotation augmentation, LSTM "
       "L = 20) with the rotated copy also panned and tilted (homography K R K^-1), with views "
       "from a moved camera warped by the frames' depth, with both, and with views from a camera "
       "moved further that turns back to the frame's content, alone and with the 3-D turn; same steps each",
       {{"",
         {Headline(paper), Headline(turned), Headline(viewed), Headline(both), Headline(fixated),
          Headline(turned_fixated)}}}});
  return grid;
}

Grid SmokeGrid() {
  Grid grid{"smoke", {}};
  grid.tables.push_back(
      {"smoke",
       "PoseNet vs all three (pipeline check)",
       "the smallest grid: PoseNet against whole view + rotation + LSTM L=2",
       {{"", {Headline(Fc(InputResize::kCrop)), Headline(Lstm(InputResize::kWholeView, 2, /*rotation=*/true))}}}});
  return grid;
}

// A shell word: quoted when it holds anything but plain path characters.
std::string ShellWord(const std::string& word) {
  if (!word.empty() &&
      word.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-+=./,:@") ==
          std::string::npos) {
    return word;
  }
  std::string quoted = "'";
  for (char c : word) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return quoted + "'";
}

std::string Number(double value) {
  char text[32];
  std::snprintf(text, sizeof(text), "%g", value);
  return text;
}

}  // namespace

std::string Variant::Name() const {
  std::string name = view == InputResize::kCrop ? "crop" : "whole";
  name += head == HeadKind::kFc ? "-fc" : "-lstm" + std::to_string(sequence_length);
  if (rotation) name += "-rot";
  if (turn_3d) name += "-3d";
  if (depth_views) name += fixated ? "-fixated-views" : "-views";
  return name;
}

std::string Variant::Description() const {
  std::string text = view == InputResize::kCrop ? "centre crop" : "whole view";
  text += head == HeadKind::kFc ? ", FC" : ", LSTM L=" + std::to_string(sequence_length);
  if (rotation) text += ", rotation";
  if (turn_3d) text += ", 3-D rotation";
  if (depth_views) text += fixated ? ", fixated depth views" : ", depth views";
  return text;
}

Grid MakeGrid(const std::string& name) {
  if (name == "paper") return PaperGrid();
  if (name == "views") return ViewsGrid();
  if (name == "smoke") return SmokeGrid();
  throw std::invalid_argument("unknown grid '" + name + "' (paper, views, smoke)");
}

Budget MakeBudget(const std::string& name) {
  Budget b;
  b.name = name;
  if (name == "small") {
    b.input_size = 96;
    b.width_multiplier = 0.25;
    b.epochs = 10;
    b.frames_per_batch = 20;
    b.learning_rate = 1e-3;
    b.rationale =
        "Sized to train the paper grid (20 runs with two seeds) on one dataset of ~450 training frames within 2 "
        "hours on 2 shared cores (docs/experiments.md): GoogLeNet at width 0.25 on 96 x 96 inputs (0.0218 G "
        "multiply-adds per frame with the FC head, 1.5% of the real network), one libtorch thread, from random "
        "weights unless --pretrained is given, hence the learning rate of 1e-3 instead of the paper's 1e-4 for "
        "fine-tuning.";
  } else if (name == "cpu") {
    // The preset's own values: the budget's fields are what RunConfig writes over it.
    const nlohmann::json preset = train::PresetSettings("cpu");
    b.preset = "cpu";
    b.input_size = preset.at("input_width").get<int>();
    b.width_multiplier = preset.at("width_multiplier").get<double>();
    b.epochs = preset.at("epochs").get<int>();
    b.frames_per_batch = 80;  // 4 windows of 20, the preset's batch at L = 20
    b.learning_rate = preset.at("learning_rate").get<double>();
    b.rationale =
        "The `cpu` preset of kestrel train (docs/training.md): the small budget's network (GoogLeNet width 0.25, 96 x "
        "96, from random weights) trained to convergence: 80 frames per step (4 windows of 20, 16 of 5, ...), a "
        "cosine learning-rate schedule from 2e-3 with 50 warm-up steps, and best.pt chosen on a validation split of "
        "the last 10% of each training recording (never the test split). About 9 minutes per run on 2 idle "
        "cores (measured on redkitchen's LSTM L = 20 row).";
  } else if (name == "full") {
    b.input_size = 224;
    b.width_multiplier = 1.0;
    b.epochs = 100;
    b.frames_per_batch = 20;
    b.learning_rate = 1e-4;
    b.rationale =
        "The real network (GoogLeNet width 1, 224 x 224, 1.50 G multiply-adds per frame) with the paper's Adam "
        "settings, for a machine with time or a GPU (--device is the trainer's); give --pretrained with an "
        "ImageNet GoogLeNet to fine-tune as the paper does.";
  } else if (name == "smoke") {
    b.input_size = 32;
    b.width_multiplier = 0.125;
    b.epochs = 1;
    b.frames_per_batch = 4;
    b.learning_rate = 1e-3;
    b.calibration_frames = 8;
    b.golden_frames = 2;
    b.rationale = "The smallest network the trainer takes, one epoch: checks the pipeline, not the method.";
  } else {
    throw std::invalid_argument("unknown budget '" + name + "' (small, cpu, full, smoke)");
  }
  return b;
}

nlohmann::json ToJson(const Budget& b) {
  return {{"name", b.name},
          {"input_size", b.input_size},
          {"width_multiplier", b.width_multiplier},
          {"epochs", b.epochs},
          {"frames_per_batch", b.frames_per_batch},
          {"learning_rate", b.learning_rate},
          {"rotation_deg", b.rotation_deg},
          {"pan_deg", b.pan_deg},
          {"tilt_deg", b.tilt_deg},
          {"views", b.views.count},
          {"view_translation_m", b.views.translation_m},
          {"view_rotation_deg", b.views.rotation_deg},
          {"fixated_views", b.fixated_views.count},
          {"fixated_translation_m", b.fixated_views.translation_m},
          {"fixated_rotation_deg", b.fixated_views.rotation_deg},
          {"calibration_frames", b.calibration_frames},
          {"golden_frames", b.golden_frames},
          {"preset", b.preset},
          {"rationale", b.rationale}};
}

train::TrainConfig RunConfig(const Variant& v, const Budget& budget, uint64_t seed, const RunEnvironment& env) {
  const int length = v.head == HeadKind::kLstm ? v.sequence_length : 1;
  if (length < 1 || budget.frames_per_batch % length != 0) {
    throw std::invalid_argument("budget '" + budget.name + "': frames_per_batch " +
                                std::to_string(budget.frames_per_batch) + " is not a multiple of the sequence length " +
                                std::to_string(length) + " of " + v.Name());
  }
  train::TrainConfig c;
  if (!budget.preset.empty()) {
    c = train::ApplyJson(c, train::PresetSettings(budget.preset), "preset '" + budget.preset + "'");
  }
  c.data = env.data;
  c.input.width = c.input.height = budget.input_size;
  c.input.resize = v.view;
  c.crop_train = train::TrainCrop::kCentre;
  c.augment_rotation_deg = v.rotation ? budget.rotation_deg : 0;
  if (v.turn_3d) {
    c.augment_pan_deg = budget.pan_deg;
    c.augment_tilt_deg = budget.tilt_deg;
  }
  // Samples per window and epoch without views, and with them: the epochs shrink by their
  // ratio, so every row of a table takes the same number of steps.
  const int copies = 1 + (c.augment_rotation_deg > 0 || v.turn_3d ? 1 : 0);
  int epochs = budget.epochs;
  if (v.depth_views) {
    const Budget::Views& views = v.fixated ? budget.fixated_views : budget.views;
    c.augment_views = views.count;
    c.view_translation_m = views.translation_m;
    c.view_rotation_deg = views.rotation_deg;
    c.view_fixate = v.fixated;
    epochs = std::max(1, int(std::lround(double(budget.epochs) * copies / (copies + c.augment_views))));
  }
  c.workers = env.workers;
  c.width_multiplier = budget.width_multiplier;
  c.head = v.head;
  c.sequence_length = length;
  c.sequence_stride = length;  // every frame once per epoch (grid.h)
  c.batch_size = budget.frames_per_batch / length;
  c.epochs = epochs;
  c.learning_rate = budget.learning_rate;
  c.seed = seed;
  c.threads = env.threads;
  c.pretrained = env.pretrained;
  train::Validate(c);
  return c;
}

std::string RunName(const Variant& variant, uint64_t seed) { return variant.Name() + "-s" + std::to_string(seed); }

std::string TrainCommand(const train::TrainConfig& c, const std::string& run_dir) {
  std::string command = "kestrel train --data " + ShellWord(c.data) + " --out " + ShellWord(run_dir);
  command += " --input-mode " + data::ToString(c.input.resize) + " --input-size " + std::to_string(c.input.width);
  if (c.input.resize == data::InputResize::kCrop) command += " --crop-train " + train::ToString(c.crop_train);
  command += " --width " + Number(c.width_multiplier) + " --head " + model::ToString(c.head);
  if (c.head == HeadKind::kLstm) {
    command += " --sequence-length " + std::to_string(c.sequence_length) + " --sequence-stride " +
               std::to_string(c.sequence_stride);
  }
  command += " --batch " + std::to_string(c.batch_size) + " --epochs " + std::to_string(c.epochs) + " --lr " +
             Number(c.learning_rate);
  if (c.lr_schedule != train::LrSchedule::kConstant) {
    command += " --lr-schedule " + train::ToString(c.lr_schedule) + " --lr-warmup " +
               std::to_string(c.lr_warmup_steps) + " --lr-final-ratio " + Number(c.lr_final_ratio);
  }
  if (c.val_fraction > 0) command += " --val-fraction " + Number(c.val_fraction);
  if (c.augment_rotation_deg > 0) command += " --augment-rotation " + Number(c.augment_rotation_deg);
  if (c.augment_pan_deg > 0 || c.augment_tilt_deg > 0) {
    command += " --augment-pan " + Number(c.augment_pan_deg) + " --augment-tilt " + Number(c.augment_tilt_deg);
  }
  if (c.augment_views > 0) {
    command += " --augment-views " + std::to_string(c.augment_views) + " --view-translation " +
               Number(c.view_translation_m) + " --view-rotation " + Number(c.view_rotation_deg);
    if (c.view_fixate) command += " --view-fixate";
  }
  command += " --seed " + std::to_string(c.seed);
  if (c.threads > 0) command += " --threads " + std::to_string(c.threads);
  command += " --workers " + std::to_string(c.workers);
  if (!c.pretrained.empty()) command += " --pretrained " + ShellWord(c.pretrained);
  return command;
}

}  // namespace kestrel::experiments
