// Everything a training run is made of, as one value that round-trips through JSON: the run
// directory's config.json and every checkpoint hold it, `kestrel train --config` reads it and
// the exporter builds the network from it. No libtorch here.
#ifndef KESTREL_TRAINER_TRAIN_TRAIN_CONFIG_H_
#define KESTREL_TRAINER_TRAIN_TRAIN_CONFIG_H_

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "trainer/data/dataset.h"
#include "trainer/data/input_config.h"
#include "trainer/data/unknown_fill.h"
#include "trainer/model/head_kind.h"
#include "trainer/model/network_size.h"

namespace kestrel::train {

// kLearnable (Kendall & Cipolla 2017): L = Lx exp(-sx) + sx + Lq exp(-sq) + sq, sx and sq
// trained. kBeta (PoseNet 2015): L = Lx + beta Lq.
enum class LossKind { kLearnable, kBeta };
// Lx = |x - x'|, Lq = |q / |q| - q'| with the L1 norm (sum of absolute values) or the
// Euclidean norm (not squared).
enum class LossNorm { kL1, kL2 };

// The learning rate over the run (lr_schedule.h has the formulas): kConstant, kCosine (from the
// base rate down to lr_final_ratio times it at the last step), kStep (times lr_step_gamma every
// lr_step_epochs epochs); each after lr_warmup_steps of linear warm-up.
enum class LrSchedule { kConstant, kCosine, kStep };
// Crop mode's training crops: centred (the paper's Table 1 baseline) or at random offsets.
enum class TrainCrop { kCentre, kRandom };
// Which validated epoch best.pt holds (checkpoint_selection.h): kLowest, the lowest validation
// score; kWithinError, the latest whose score is within one standard error of the lowest.
enum class ValSelection { kLowest, kWithinError };

std::string ToString(LossKind kind);        // "learnable", "beta"
std::string ToString(LossNorm norm);        // "l1", "l2"
std::string ToString(LrSchedule schedule);  // "constant", "cosine", "step"
std::string ToString(TrainCrop crop);       // "centre", "random"
std::string ToString(ValSelection rule);    // "lowest", "within-error"
LossKind ParseLossKind(const std::string& name);
LossNorm ParseLossNorm(const std::string& name);
LrSchedule ParseLrSchedule(const std::string& name);
TrainCrop ParseTrainCrop(const std::string& name);
ValSelection ParseValSelection(const std::string& name);

// Loader threads decode and preprocess frames; beyond this many they only wait for each other
// (and a thousand exhaust what the system grants a process).
inline constexpr int kMaxWorkers = 64;

struct TrainConfig {
  // Data.
  std::string data;  // dataset folder (trainer/data/dataset.h)
  data::DatasetFormat format = data::DatasetFormat::kAuto;
  bool skip_bad = false;            // leave bad frames out (data::LoadOptions::skip_bad) instead of failing
  data::InputConfig input;          // size, whole-view or crop, normalisation, quantization
  double augment_rotation_deg = 0;  // paper: 20; 0 turns the rotated copies off
  // New views (data::LoaderOptions, docs/augmentation.md): the rotated copy's pan and tilt
  // ranges (0 and 0: the paper's roll alone), what unknown pixels become, and depth-synthesized
  // views per window with the largest move and turn of their camera.
  double augment_pan_deg = 0;
  double augment_tilt_deg = 0;
  data::UnknownFill augment_fill = data::UnknownFill::kBlack;
  int augment_views = 0;
  double view_translation_m = 0;
  double view_rotation_deg = 0;
  bool view_fixate = false;  // data::LoaderOptions::view_fixate
  // fx, fy, cx, cy (pixels at the images' own size) of frames the dataset has no intrinsics for
  // (data::LoadOptions::camera); empty: none.
  std::vector<double> intrinsics;
  int workers = 2;                            // loader threads, at most kMaxWorkers
  int sequence_stride = 1;                    // training windows start every `sequence_stride` frames
  TrainCrop crop_train = TrainCrop::kRandom;  // crop mode only
  // Validation split carved from the training split (data/validation_split.h): the last
  // val_fraction of each training recording, and every recording named in val_recordings.
  // Evaluated with the test split; it alone picks best.pt and stops early.
  double val_fraction = 0;
  std::vector<std::string> val_recordings;
  int early_stop_patience = 0;  // > 0: stop after this many evaluations without a better validation score
  ValSelection val_selection = ValSelection::kLowest;
  // After the run: train the same network again from its first step on every training frame,
  // the validation frames included, on the same schedule, and stop at the epoch best.pt holds
  // (refit.pt in the run directory, trainer.h). Needs a validation split.
  bool refit = false;

  // Model.
  double width_multiplier = 1.0;
  model::HeadKind head = model::HeadKind::kFc;
  int sequence_length = 1;  // frames per window; > 1 needs the LSTM head
  int fc_features = 2048;
  int lstm_hidden = 64;
  double dropout = 0.5;
  bool aux_heads = false;
  double aux_loss_weight = 0.3;
  bool loss_all_steps = true;  // LSTM: loss on every step of the window, or on the last only

  // Loss.
  LossKind loss = LossKind::kLearnable;
  LossNorm loss_norm = LossNorm::kL1;
  double beta = 500;  // kBeta; PoseNet used 120..750 indoors, 250..2000 outdoors
  double sx_init = 0;
  double sq_init = -3;

  // Optimiser: Adam with the paper's defaults.
  int batch_size = 8;
  int epochs = 30;
  double learning_rate = 1e-4;
  double adam_beta1 = 0.9;
  double adam_beta2 = 0.999;
  double adam_eps = 1e-8;
  double weight_decay = 0;
  LrSchedule lr_schedule = LrSchedule::kConstant;
  int64_t lr_warmup_steps = 0;
  double lr_final_ratio = 0.01;  // kCosine: the last step's rate over the base rate
  int lr_step_epochs = 10;       // kStep
  double lr_step_gamma = 0.1;    // kStep
  double grad_clip_norm = 0;     // > 0: gradients rescaled to at most this global L2 norm
  uint64_t seed = 1;
  bool deterministic = false;      // deterministic kernels only (slower on some devices)
  bool channels_last = true;       // the network's activations in channels-last memory (faster on the CPU)
  int64_t max_steps = 0;           // > 0: stop after this many optimiser steps in all (tests, smoke runs)
  int64_t stop_after_epoch = 0;    // > 0: stop after this epoch; the schedule still spans `epochs` (a refit)
  int checkpoint_every_steps = 0;  // 0: a checkpoint at the end of every epoch only
  int eval_every_epochs = 1;       // test-split errors every N epochs (0: never)

  // Engine.
  int threads = 0;             // 0: every core
  std::string device = "cpu";  // "cpu", "cuda", "cuda:1", ...

  // Pretrained backbone (trainer/model/pretrained.h): an .onnx file in torchvision's layout, or
  // a BVLC .caffemodel with its deploy.prototxt.
  std::string pretrained;
  std::string pretrained_prototxt;  // default: deploy.prototxt beside the .caffemodel
  bool pretrained_crop_5x5 = false;
  // The input normalisation the file's weights expect (pretrained.h); empty: ONNX files expect
  // this run's, Caffe files BVLC's. torchvision's ImageNet GoogLeNet (transform_input=False)
  // expects mean 0.5, std 0.5.
  std::vector<float> pretrained_mean;  // 3 values or none
  std::vector<float> pretrained_std;
  std::string pretrained_channel_order;  // "rgb", "bgr"; empty: rgb for ONNX, bgr for Caffe
};

// Every key, with its value in `config`.
nlohmann::json ToJson(const TrainConfig& config);
// Starts from `base` and applies the keys of `json`; an unknown key, a value of the wrong type
// or an invalid choice throws std::invalid_argument naming the key and `source` (a file name
// or "--flags").
TrainConfig ApplyJson(const TrainConfig& base, const nlohmann::json& json, const std::string& source);
// A configuration a run stored (config.json, a checkpoint): ApplyJson on the defaults, except
// that a key the file predates keeps the meaning it had then (no input_resample: bilinear; no
// channels_last: NCHW).
TrainConfig ApplyStoredJson(const nlohmann::json& json, const std::string& source);
// Checks the combination (sizes > 0, L > 1 only with the LSTM head, ...) and the network's size
// (EstimateNetworkSize: at most model::kMaxParameters parameters, no weight or per-frame
// activation beyond Model::kMaxTensorElements, and on the CPU a TrainingBytesEstimate within the
// machine's memory); throws std::invalid_argument saying which key (and flag) is wrong.
void Validate(const TrainConfig& config);

// The network `config` builds, counted from its description (no allocation); the auxiliary
// heads (training only, 2.2 million parameters each at width 1) are left out.
model::NetworkSize EstimateNetworkSize(const TrainConfig& config);
// About what training keeps in memory at once (float32): weights, gradients, Adam's moments,
// and per frame of a batch what the backward pass keeps and the loader's input.
double TrainingBytesEstimate(const TrainConfig& config, const model::NetworkSize& size);

}  // namespace kestrel::train

#endif  // KESTREL_TRAINER_TRAIN_TRAIN_CONFIG_H_
