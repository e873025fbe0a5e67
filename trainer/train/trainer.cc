#include "trainer/train/trainer.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <set>
#include <stdexcept>

#include <torch/torch.h>

#include "trainer/data/batch_loader.h"
#include "trainer/data/text_file.h"
#include "trainer/data/validation_split.h"
#include "trainer/eval/plots.h"
#include "trainer/model/posenet.h"
#include "trainer/model/pretrained.h"
#include "trainer/train/checkpoint.h"
#include "trainer/train/checkpoint_selection.h"
#include "trainer/train/data_parallel.h"
#include "trainer/train/engine.h"
#include "trainer/train/loss.h"
#include "trainer/train/lr_schedule.h"
#include "trainer/train/predictor.h"
#include "trainer/train/run_log.h"
#include "trainer/train/training_group.h"
#include "trainer/util/atomic_file.h"
#include "trainer/util/progress.h"

namespace kestrel::train {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
constexpr const char* kConfigFile = "config.json";

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

std::string RunTitle(const TrainConfig& c) {
  fs::path data = fs::path(c.data).lexically_normal();
  if (data.filename().empty()) data = data.parent_path();  // "dir/"
  char title[256];
  std::snprintf(title, sizeof(title), "%s: %s L=%d, width %g, %dx%d, rotation %g", data.filename().string().c_str(),
                model::ToString(c.head).c_str(), c.sequence_length, c.width_multiplier, c.input.width, c.input.height,
                c.augment_rotation_deg);
  return title;
}

void PlotCurves(const RunLog& log, const fs::path& run_dir, const std::string& title) {
  if (!log.rows().empty()) eval::PlotErrorCurves(ErrorCurves(log.rows()), run_dir / "error_curves.png", title);
}

std::string Percent(double share) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.1f%%", 100.0 * share);
  return text;
}

std::string ErrorsText(const eval::ErrorSummary& s) {
  char text[96];
  std::snprintf(text, sizeof(text), "median %.3f m, %.2f deg", s.median_position_m, s.median_orientation_deg);
  return text;
}

// Bad frames left out are never silent: each is named on stderr (also with KESTREL_QUIET).
void ReportSkipped(const data::Dataset& dataset) {
  const std::string report = data::SkippedReport(dataset);
  if (!report.empty()) std::fprintf(stderr, "%s\n", report.c_str());
}

bool HasValidationSplit(const TrainConfig& config) { return config.val_fraction > 0 || !config.val_recordings.empty(); }

// The epoch the run stops after: stop_after_epoch cuts it short without changing the schedule.
int64_t LastEpoch(const TrainConfig& config) {
  return config.stop_after_epoch > 0 ? std::min<int64_t>(config.stop_after_epoch, config.epochs) : config.epochs;
}

bool AllFinite(const std::vector<torch::Tensor>& tensors) {
  for (const torch::Tensor& t : tensors) {
    if (!torch::isfinite(t).all().item<bool>()) return false;
  }
  return true;
}

model::InputNormalisation FedNormalisation(const data::InputConfig& input) {
  model::InputNormalisation n;
  n.mean = input.mean;
  n.std_dev = input.std_dev;
  n.order = input.order;
  return n;
}

// What the pretrained file's weights expect, when the config says.
std::optional<model::InputNormalisation> FileNormalisation(const TrainConfig& c) {
  if (c.pretrained_mean.empty() && c.pretrained_channel_order.empty()) return std::nullopt;
  const bool caffe = fs::path(c.pretrained).extension() == ".caffemodel";
  model::InputNormalisation n = caffe ? model::BvlcNormalisation() : FedNormalisation(c.input);
  if (!c.pretrained_mean.empty()) {
    std::copy(c.pretrained_mean.begin(), c.pretrained_mean.end(), n.mean.begin());
    std::copy(c.pretrained_std.begin(), c.pretrained_std.end(), n.std_dev.begin());
  }
  if (!c.pretrained_channel_order.empty()) {
    n.order = c.pretrained_channel_order == "bgr" ? ChannelOrder::kBgr : ChannelOrder::kRgb;
  }
  return n;
}

// What the run's outcome depends on in its data: every training and validation frame's place
// (recording, frame number) and label, in order, hashed (FNV-1a, 64 bits). Image paths are left
// out, so a dataset folder that moved (resume may change `data`) keeps its fingerprint.
std::string FrameFingerprint(const data::Dataset& train, const std::optional<data::Dataset>& validation) {
  uint64_t hash = 14695981039346656037ull;
  auto add = [&hash](const std::string& text) {
    for (const unsigned char c : text) hash = (hash ^ c) * 1099511628211ull;
  };
  for (const data::Dataset* split : {&train, validation ? &*validation : nullptr}) {
    if (split == nullptr) continue;
    add("split " + std::to_string(split->frames.size()) + "\n");
    for (const data::FrameRecord& f : split->frames) {
      const Eigen::Quaterniond& q = f.pose.orientation;
      char line[320];
      std::snprintf(line, sizeof(line), "%s %lld %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n", f.recording.c_str(),
                    static_cast<long long>(f.frame_number), f.pose.position.x(), f.pose.position.y(),
                    f.pose.position.z(), q.w(), q.x(), q.y(), q.z());
      add(line);
    }
  }
  char hex[17];
  std::snprintf(hex, sizeof(hex), "%016llx", static_cast<unsigned long long>(hash));
  return hex;
}

// An empty part of a batch (a batch smaller than the group) still runs the forward and backward
// passes, whose synchronised BatchNorms are collectives, with a loss that adds nothing.
torch::Tensor ZeroLoss(const model::PoseNetOutput& output) {
  torch::Tensor sum = output.pose.position.sum() + output.pose.orientation.sum();
  for (const model::PosePrediction& aux : output.aux) sum = sum + aux.position.sum() + aux.orientation.sum();
  return sum * 0;
}

// One training run: a single process (group == nullptr) or one rank of a data-parallel group
// (data_parallel.h), of which rank 0 alone reads and writes the run directory.
class TrainingRun {
 public:
  TrainingRun(TrainConfig config, fs::path run_dir, bool resume, TrainingGroup* group, bool resume_anyway = false)
      : config_(std::move(config)),
        run_dir_(std::move(run_dir)),
        resume_(resume),
        resume_anyway_(resume_anyway),
        group_(group),
        engine_(ConfigureEngine({config_.threads, config_.deterministic, config_.device})),
        log_(run_dir_ / "log.csv"),
        selection_(config_.val_selection) {
    if (group_ != nullptr) group_->Start(engine_.device);
  }

  TrainResult Run();

 private:
  // Everything that can refuse the configuration or the data; a new run creates no file yet.
  void Prepare();
  // A new run's directory, config.json and log.csv; the group's common start.
  void OpenRun();
  // One optimiser step; false when the loss is not finite (nothing is changed then).
  bool Step(const data::Batch& batch, double* loss_value, std::vector<eval::FrameError>* errors);
  bool ModelFinite();
  void SaveTo(const fs::path& file);
  std::vector<geometry::CameraPose> EvaluateTest(eval::ErrorSummary* summary);
  std::vector<eval::FrameError> EvaluateValidation();
  // Validation and test errors of the network as it is now, into `row` (and `result`).
  std::vector<geometry::CameraPose> Evaluate(LogRow* row, TrainResult* result);
  // Replays the log's rows through selection_: which epoch best.pt holds, the lowest score and the
  // evaluations since it.
  void RestoreSelection();
  data::LoaderOptions TrainLoaderOptions() const;
  void PrintPlan(const data::BatchLoader& loader, size_t window_count);
  // The epoch's steps; a result when the run stops inside the epoch (max_steps, a loss that is
  // not finite).
  std::optional<TrainResult> TrainEpoch(data::BatchLoader& loader, int64_t total_steps, TrainResult& result);
  // The epoch's log row, its evaluation and best.pt selection; true when it is the new best.
  bool EndEpoch(TrainResult* result, std::vector<geometry::CameraPose>* test_predictions);
  // `result` completed with how the run ended and its speed.
  TrainResult Finish(TrainResult& result, TrainResult::Outcome outcome, std::string message) const;
  bool PatienceSpent() const;
  TrainResult StopEarly(TrainResult& result) const;
  TrainResult StopNonFinite(TrainResult& result, double loss_value) const;
  bool HasValidation() const { return val_set_.has_value(); }
  bool IsRoot() const { return group_ == nullptr || group_->is_root(); }

  TrainConfig config_;
  fs::path run_dir_;
  bool resume_;
  bool resume_anyway_;  // go on although the frames differ from the checkpoint's
  TrainingGroup* group_;
  Engine engine_;
  RunLog log_;
  std::string title_;

  std::optional<data::Dataset> train_set_;
  std::optional<data::Dataset> test_set_;
  std::optional<data::Dataset> val_set_;
  std::string data_fingerprint_;      // FrameFingerprint of the frames this run trains on
  eval::ErrorSummary val_reference_;  // the mean-pose baseline on the validation frames
  CheckpointSelection selection_;     // which epoch best.pt holds
  int64_t steps_per_epoch_ = 1;
  model::PoseNet model_{nullptr};
  PoseLoss loss_{nullptr};
  std::vector<torch::Tensor> parameters_;  // the optimiser's: model, then loss
  std::unique_ptr<torch::optim::Adam> optimizer_;
  TrainingState state_;
  int64_t last_saved_step_ = 0;
  // This process's steps (a resumed run's since the resume): the speed TrainResult reports.
  struct Throughput {
    double seconds = 0, wait = 0;  // wait: the part of `seconds` spent waiting for batches
    int64_t frames = 0, steps = 0;
  };
  Throughput throughput_;
};

void TrainingRun::Prepare() {
  Validate(config_);
  if (group_ != nullptr && config_.batch_size < group_->world_size()) {
    throw std::invalid_argument("training config: batch_size " + std::to_string(config_.batch_size) +
                                " is the whole group's batch: it must be at least the world size " +
                                std::to_string(group_->world_size()));
  }
  title_ = RunTitle(config_);
  torch::manual_seed(config_.seed);
  data::LoadOptions load;
  load.skip_bad = config_.skip_bad;
  if (!config_.intrinsics.empty()) {
    const std::vector<double>& k = config_.intrinsics;
    load.camera = data::Pinhole(k[0], k[1], k[2], k[3]);
  }
  data::Dataset train_split = data::LoadDataset(config_.data, data::Split::kTrain, config_.format, load);
  ReportSkipped(train_split);
  if (HasValidationSplit(config_)) {
    data::TrainValidationSplit split = SplitValidation(config_, train_split);
    train_set_ = std::move(split.train);
    val_set_ = std::move(split.validation);
    val_reference_ = eval::Summarize(
        eval::ComputeFrameErrors(eval::Poses(*val_set_), eval::MeanPoseBaseline(*train_set_, *val_set_)));
    if (util::Progress::Enabled()) {
      std::fprintf(stderr,
                   "validation: %zu of the %zu training frames (mean-pose baseline there: %s); selection score = "
                   "position / %.3f m + orientation / %.2f deg\n",
                   val_set_->frames.size(), train_split.frames.size(), ErrorsText(val_reference_).c_str(),
                   val_reference_.median_position_m, val_reference_.median_orientation_deg);
    }
  } else {
    train_set_ = std::move(train_split);
  }
  if (config_.eval_every_epochs > 0) {
    test_set_ = data::LoadDataset(config_.data, data::Split::kTest, config_.format, load);
    ReportSkipped(*test_set_);
  }

  data_fingerprint_ = FrameFingerprint(*train_set_, val_set_);
  model_ = model::PoseNet(ModelOptions(config_));
  loss_ = PoseLoss(LossOptions(config_));
  if (!resume_ && !config_.pretrained.empty() && IsRoot()) {  // a group gets it from rank 0
    model::PretrainedOptions options;
    options.path = config_.pretrained;
    options.prototxt = config_.pretrained_prototxt;
    options.crop_5x5 = config_.pretrained_crop_5x5;
    options.file_normalisation = FileNormalisation(config_);
    const model::PretrainedReport report =
        model::LoadPretrainedBackbone(model_->backbone, options, FedNormalisation(config_.input));
    if (util::Progress::Enabled()) {
      std::fprintf(stderr, "pretrained: %d convolutions from %s", report.convolutions, config_.pretrained.c_str());
      for (const std::string& note : report.notes) std::fprintf(stderr, "; %s", note.c_str());
      std::fprintf(stderr, "\n");
    }
  }
  if (!resume_) {
    // The training set's position frame (posenet.h): mean and RMS distance to it.
    const std::vector<geometry::CameraPose> poses = eval::Poses(*train_set_);
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto& p : poses) mean += p.position / double(poses.size());
    double square_sum = 0;
    for (const auto& p : poses) square_sum += (p.position - mean).squaredNorm();
    const double rms = std::sqrt(square_sum / double(std::max<size_t>(poses.size(), 1)));
    const double scale = std::max(rms, 1e-3);
    model_->SetPositionFrame(torch::tensor({float(mean.x()), float(mean.y()), float(mean.z())}), scale);
  }
  model_->to(engine_.device);
  loss_->to(engine_.device);
  parameters_ = model_->parameters();
  for (const torch::Tensor& p : loss_->parameters()) parameters_.push_back(p);
  optimizer_ = MakeOptimizer(config_, model_, loss_);
  if (resume_ && IsRoot()) {
    // Bit for bit only on the frames it was trained on (a checkpoint from before fingerprints has none).
    const std::string trained_on = ReadCheckpointFingerprint(CheckpointPath(run_dir_));
    if (!trained_on.empty() && trained_on != data_fingerprint_) {
      const std::string what = config_.data + " gives other training or validation frames (data fingerprint " +
                               data_fingerprint_ + ") than " + CheckpointPath(run_dir_).string() + " was trained on (" +
                               trained_on + ")";
      if (!resume_anyway_) {
        throw std::invalid_argument("--resume: " + what +
                                    ", so the run would not continue the same training; give --resume-anyway to go "
                                    "on with these frames");
      }
      std::fprintf(stderr, "resume: %s; going on with them (--resume-anyway)\n", what.c_str());
    }
    state_ = LoadCheckpoint(CheckpointPath(run_dir_), model_, &loss_, optimizer_.get(), engine_.device);
    log_.Load(state_.epoch);
    log_.Rewrite();
    RestoreSelection();
    if (util::Progress::Enabled()) {
      std::fprintf(stderr, "resume: %s at epoch %lld, step %lld of it (global step %lld)\n",
                   CheckpointPath(run_dir_).c_str(), static_cast<long long>(state_.epoch + 1),
                   static_cast<long long>(state_.step_in_epoch), static_cast<long long>(state_.global_step));
    }
  } else if (IsRoot() && fs::exists(CheckpointPath(run_dir_))) {
    throw std::invalid_argument(run_dir_.string() + " already holds a run (continue it with --resume)");
  }
}

void TrainingRun::OpenRun() {
  if (!resume_ && IsRoot()) {
    fs::create_directories(run_dir_);
    util::WriteFileAtomically(run_dir_ / kConfigFile, ToJson(config_).dump(2) + "\n");
    log_.Create();
  }
  if (IsRoot()) {
    // What a killed process was writing when it died.
    const int stale = util::RemoveStaleTemporaries(run_dir_);
    if (stale > 0 && util::Progress::Enabled()) {
      std::fprintf(stderr, "removed %d unfinished temporary file(s) of a killed run from %s\n", stale,
                   run_dir_.c_str());
    }
  }
  if (group_ != nullptr) {
    BroadcastFromRoot(*group_, model_, loss_, *optimizer_, /*with_optimizer=*/resume_, &state_);
    UseSynchronisedBatchNorm(*model_, *group_);
  }
  last_saved_step_ = state_.global_step;
}

bool TrainingRun::Step(const data::Batch& batch, double* loss_value, std::vector<eval::FrameError>* errors) {
  const int64_t b = batch.batch;
  const int64_t l = batch.length;
  // The batch outlives the step: the tensors may alias its buffers.
  auto from = [&](const void* data, std::vector<int64_t> shape, torch::ScalarType type) {
    return torch::from_blob(const_cast<void*>(data), shape, type).to(engine_.device);
  };
  const torch::Tensor images =
      from(batch.images.data(), {b, l, batch.height, batch.width, batch.channels}, torch::kChar);
  const torch::Tensor positions = from(batch.positions.data(), {b, l, 3}, torch::kFloat);
  const torch::Tensor orientations = from(batch.orientations.data(), {b, l, 4}, torch::kFloat);

  const double learning_rate = LearningRateAt(config_, state_.global_step, steps_per_epoch_);
  for (torch::optim::OptimizerParamGroup& param_group : optimizer_->param_groups()) {
    static_cast<torch::optim::AdamOptions&>(param_group.options()).lr(learning_rate);
  }
  if (group_ != nullptr) torch::manual_seed(DropoutSeed(config_.seed, state_.global_step, group_->rank()));
  model_->train();
  const model::PoseNetOutput output = model_->forward(images);
  if (group_ == nullptr) {
    const PoseLossTerms terms =
        NetworkLoss(loss_, output, positions, orientations, config_.loss_all_steps, config_.aux_loss_weight);
    *loss_value = terms.total.item<double>();
    if (!std::isfinite(*loss_value)) return false;
    optimizer_->zero_grad();
    terms.total.backward();
  } else {
    // This part's share of the whole batch's loss; the sum of all ranks' gradients is the
    // whole batch's gradient (data_parallel.h).
    const torch::Tensor part_loss =
        b == 0 ? ZeroLoss(output)
               : NetworkLoss(loss_, output, positions, orientations, config_.loss_all_steps, config_.aux_loss_weight)
                         .total *
                     (static_cast<double>(b) / batch.whole_batch);
    optimizer_->zero_grad();
    part_loss.backward();
    *loss_value = SumGradients(*group_, parameters_, part_loss.item<double>());
    if (!std::isfinite(*loss_value)) return false;  // every rank sees the same sum
  }
  // After the group's sum: every rank clips the same gradients by the same factor.
  if (config_.grad_clip_norm > 0) torch::nn::utils::clip_grad_norm_(parameters_, config_.grad_clip_norm);
  optimizer_->step();

  // Errors of the predictions the loss saw.
  const torch::Tensor p = output.pose.position.detach().to(torch::kCPU).contiguous();
  const torch::Tensor q = output.pose.orientation.detach().to(torch::kCPU).contiguous();
  const int64_t first_step = config_.loss_all_steps ? 0 : l - 1;
  for (int64_t i = 0; i < b; ++i) {
    for (int64_t t = first_step; t < l; ++t) {
      const int64_t k = i * l + t;
      const geometry::CameraPose predicted = ToCameraPose(p.data_ptr<float>() + 3 * k, q.data_ptr<float>() + 4 * k);
      const geometry::CameraPose truth = ToCameraPose(&batch.positions[3 * k], &batch.orientations[4 * k]);
      errors->push_back(eval::ComputeFrameError(truth, predicted));
    }
  }
  return true;
}

// Parameters and buffers are the same on every rank, so every rank gets the same answer.
bool TrainingRun::ModelFinite() { return AllFinite(model_->parameters()) && AllFinite(model_->buffers()); }

void TrainingRun::SaveTo(const fs::path& file) {
  if (IsRoot()) SaveCheckpoint(file, config_, model_, loss_, *optimizer_, state_, engine_.device, data_fingerprint_);
}

std::vector<geometry::CameraPose> TrainingRun::EvaluateTest(eval::ErrorSummary* summary) {
  std::vector<geometry::CameraPose> predicted = PredictPoses(model_, *test_set_, config_, engine_.device, "", group_);
  *summary = eval::Summarize(eval::ComputeFrameErrors(eval::Poses(*test_set_), predicted));
  return predicted;
}

std::vector<eval::FrameError> TrainingRun::EvaluateValidation() {
  const std::vector<geometry::CameraPose> predicted =
      PredictPoses(model_, *val_set_, config_, engine_.device, "", group_);
  return eval::ComputeFrameErrors(eval::Poses(*val_set_), predicted);
}

std::vector<geometry::CameraPose> TrainingRun::Evaluate(LogRow* row, TrainResult* result) {
  if (HasValidation()) {
    const std::vector<eval::FrameError> errors = EvaluateValidation();
    const eval::ErrorSummary validation = eval::Summarize(errors);
    result->validation = validation;
    row->val_position_m = validation.median_position_m;
    row->val_orientation_deg = validation.median_orientation_deg;
    row->val_score = eval::SelectionScore(validation, val_reference_);
    row->val_score_se = eval::SelectionScoreStandardError(errors, val_reference_);
  }
  std::vector<geometry::CameraPose> predicted;
  if (test_set_) {
    eval::ErrorSummary test;
    predicted = EvaluateTest(&test);
    result->test = test;
    row->test_position_m = test.median_position_m;
    row->test_orientation_deg = test.median_orientation_deg;
    row->test_mean_position_m = test.mean_position_m;
    row->test_mean_orientation_deg = test.mean_orientation_deg;
  }
  return predicted;
}

void TrainingRun::RestoreSelection() {
  for (const LogRow& row : log_.rows()) selection_.Offer(row);
}

data::LoaderOptions TrainingRun::TrainLoaderOptions() const {
  data::LoaderOptions options;
  options.batch_size = config_.batch_size;
  options.shuffle = true;
  options.seed = config_.seed;
  options.workers = config_.workers;
  options.augment_rotation_deg = config_.augment_rotation_deg;
  options.augment_pan_deg = config_.augment_pan_deg;
  options.augment_tilt_deg = config_.augment_tilt_deg;
  options.augment_fill = config_.augment_fill;
  options.augment_views = config_.augment_views;
  options.view_translation_m = config_.view_translation_m;
  options.view_rotation_deg = config_.view_rotation_deg;
  options.view_fixate = config_.view_fixate;
  options.random_crop = config_.crop_train == TrainCrop::kRandom;
  options.input = config_.input;
  if (group_ != nullptr) {
    options.shards = group_->world_size();
    options.shard = group_->rank();
  }
  return options;
}

void TrainingRun::PrintPlan(const data::BatchLoader& loader, size_t window_count) {
  if (!util::Progress::Enabled()) return;
  std::fprintf(stderr,
               "train: %zu frames, %zu windows of %d, %lld samples / epoch, %lld steps / epoch | %.3g G "
               "multiply-adds / frame | %s, %d threads | %s\n",
               train_set_->frames.size(), window_count, config_.sequence_length,
               static_cast<long long>(loader.SamplesPerEpoch()), static_cast<long long>(steps_per_epoch_),
               model_->MultiplyAdds() / 1e9, engine_.device.str().c_str(), engine_.threads, run_dir_.c_str());
  if (group_ != nullptr) {
    std::fprintf(stderr, "train: %s (%s), %d samples of each batch of %d\n", group_->Name().c_str(),
                 group_->backend().c_str(), config_.batch_size / group_->world_size(), config_.batch_size);
  }
}

TrainResult TrainingRun::Finish(TrainResult& result, TrainResult::Outcome outcome, std::string message) const {
  result.outcome = outcome;
  result.message = std::move(message);
  result.epochs_done = state_.epoch;
  result.global_step = state_.global_step;
  result.images_per_second = throughput_.seconds > 0 ? throughput_.frames / throughput_.seconds : 0;
  result.data_wait_share = throughput_.seconds > 0 ? throughput_.wait / throughput_.seconds : 0;
  result.skipped_items = train_set_->skipped.size() + (test_set_ ? test_set_->skipped.size() : 0);
  result.best = selection_.held();
  return result;
}

bool TrainingRun::PatienceSpent() const {
  return config_.early_stop_patience > 0 && selection_.evaluations_since_lowest() >= config_.early_stop_patience;
}

TrainResult TrainingRun::StopEarly(TrainResult& result) const {
  return Finish(result, TrainResult::Outcome::kStoppedEarly,
                "stopped early after epoch " + std::to_string(state_.epoch) + ": no better validation score in " +
                    std::to_string(selection_.evaluations_since_lowest()) + " evaluations since epoch " +
                    std::to_string(selection_.lowest() ? selection_.lowest()->epoch : 0) + " (the lowest)");
}

TrainResult TrainingRun::StopNonFinite(TrainResult& result, double loss_value) const {
  char text[256];
  std::snprintf(text, sizeof(text),
                "loss became %g at epoch %lld, step %lld: stopped; %s keeps the last good checkpoint (step %lld)",
                loss_value, static_cast<long long>(state_.epoch + 1), static_cast<long long>(state_.step_in_epoch + 1),
                CheckpointPath(run_dir_).c_str(), static_cast<long long>(last_saved_step_));
  return Finish(result, TrainResult::Outcome::kNonFiniteLoss, text);
}

std::optional<TrainResult> TrainingRun::TrainEpoch(data::BatchLoader& loader, int64_t total_steps,
                                                   TrainResult& result) {
  data::Batch batch;
  loader.StartEpoch(state_.epoch);
  // A checkpoint taken inside the epoch: replay the batches it had done (same plan, same
  // draws), without training on them.
  for (int64_t s = 0; s < state_.step_in_epoch; ++s) loader.Next(&batch);
  // The steps this epoch will run: all of them, or up to max_steps.
  const int64_t epoch_end_step = std::min(steps_per_epoch_, state_.step_in_epoch + total_steps - state_.global_step);
  std::string label = "epoch " + std::to_string(state_.epoch + 1) + "/" + std::to_string(LastEpoch(config_));
  if (LastEpoch(config_) < config_.epochs) label += " of " + std::to_string(config_.epochs);  // a refit's stop
  util::Progress progress(label, epoch_end_step, "step");
  // The epoch's sums live in state_, so a checkpoint taken inside the epoch carries them.
  Clock::time_point step_start = Clock::now();
  while (loader.Next(&batch)) {
    double loss_value = 0;
    if (!Step(batch, &loss_value, &state_.epoch_errors)) return StopNonFinite(result, loss_value);
    const double seconds = Seconds(Clock::now() - step_start);
    step_start = Clock::now();
    ++state_.step_in_epoch;
    ++state_.global_step;
    ++throughput_.steps;
    state_.epoch_loss_sum += loss_value;
    state_.epoch_seconds += seconds;
    state_.epoch_wait_seconds += batch.wait_seconds;
    // The whole group's frames: the group's images per second.
    state_.epoch_frames += static_cast<int64_t>(batch.whole_batch) * batch.length;
    throughput_.seconds += seconds;
    throughput_.wait += batch.wait_seconds;
    throughput_.frames += static_cast<int64_t>(batch.whole_batch) * batch.length;

    char extra[160];
    const double left = (total_steps - state_.global_step) * throughput_.seconds / throughput_.steps;
    std::snprintf(extra, sizeof(extra), "loss %.4f  %.1f img/s  data wait %s  run left %.1f min", loss_value,
                  state_.epoch_frames / state_.epoch_seconds,
                  Percent(state_.epoch_wait_seconds / state_.epoch_seconds).c_str(), left / 60.0);
    progress.Update(state_.step_in_epoch, extra);

    const bool at_max_steps = config_.max_steps > 0 && state_.global_step >= config_.max_steps;
    const bool checkpoint_due =
        config_.checkpoint_every_steps > 0 && state_.global_step % config_.checkpoint_every_steps == 0;
    if (at_max_steps || checkpoint_due) {
      if (!ModelFinite()) return StopNonFinite(result, std::numeric_limits<double>::quiet_NaN());
      SaveTo(CheckpointPath(run_dir_));
      last_saved_step_ = state_.global_step;
    }
    if (at_max_steps) {
      progress.Finish(extra);
      return Finish(result, TrainResult::Outcome::kReachedMaxSteps,
                    "stopped after " + std::to_string(state_.global_step) + " steps (max_steps)");
    }
  }
  progress.Finish();
  return std::nullopt;
}

bool TrainingRun::EndEpoch(TrainResult* result, std::vector<geometry::CameraPose>* test_predictions) {
  const int64_t epoch_steps = state_.step_in_epoch;
  LogRow row;
  row.epoch = state_.epoch + 1;
  row.global_step = state_.global_step;
  if (group_ != nullptr) state_.epoch_errors = GatherFrameErrors(*group_, state_.epoch_errors);
  if (epoch_steps > 0) {
    const eval::ErrorSummary train = eval::Summarize(state_.epoch_errors);
    result->train = train;
    row.seconds = state_.epoch_seconds;
    row.train_loss = state_.epoch_loss_sum / double(epoch_steps);
    row.train_position_m = train.median_position_m;
    row.train_orientation_deg = train.median_orientation_deg;
    row.images_per_second = double(state_.epoch_frames) / state_.epoch_seconds;
    row.data_wait_share = state_.epoch_wait_seconds / state_.epoch_seconds;
    // From the schedule, not from this process's steps: a resumed epoch may have none left.
    row.learning_rate = LearningRateAt(config_, state_.global_step - 1, steps_per_epoch_);
  }
  // The next epoch starts empty.
  const int64_t global_step = state_.global_step;
  state_ = TrainingState();
  state_.epoch = row.epoch;
  state_.global_step = global_step;
  if (loss_->sx.defined()) {
    row.sx = loss_->sx.item<double>();
    row.sq = loss_->sq.item<double>();
  }
  const bool last_epoch = state_.epoch == LastEpoch(config_);
  std::string summary = "epoch " + std::to_string(state_.epoch);
  if (result->train) summary += ": train " + ErrorsText(*result->train);
  bool improved = false;
  if ((test_set_ || HasValidation()) && (state_.epoch % config_.eval_every_epochs == 0 || last_epoch)) {
    *test_predictions = Evaluate(&row, result);
    if (HasValidation()) {
      improved = selection_.Offer(row);
      char score[64];
      std::snprintf(score, sizeof(score), " (score %.3f +- %.3f%s)", row.val_score, row.val_score_se,
                    improved ? ", best" : "");
      summary += ", val " + ErrorsText(*result->validation) + score;
    }
    if (test_set_) summary += ", test " + ErrorsText(*result->test);
  }
  if (util::Progress::Enabled()) std::fprintf(stderr, "%s\n", summary.c_str());
  if (IsRoot()) {
    log_.Append(row);
    PlotCurves(log_, run_dir_, title_);
  }
  return improved;
}

TrainResult TrainingRun::Run() {
  Prepare();
  std::vector<data::Window> windows =
      data::MakeSequences(*train_set_, config_.sequence_length, config_.sequence_stride);
  if (windows.empty()) {
    throw std::invalid_argument(config_.data + ": no window of " + std::to_string(config_.sequence_length) +
                                " consecutive frames in the training split");
  }
  const size_t window_count = windows.size();
  data::BatchLoader loader(*train_set_, std::move(windows), TrainLoaderOptions());
  if (loader.SamplesPerEpoch() * config_.sequence_length < 2) {
    throw std::invalid_argument(config_.data +
                                ": the training split gives one frame per epoch; training needs at least two in a "
                                "batch (BatchNorm)");
  }
  OpenRun();
  steps_per_epoch_ = loader.BatchesPerEpoch();
  int64_t total_steps = LastEpoch(config_) * steps_per_epoch_;
  if (config_.max_steps > 0) total_steps = std::min(total_steps, config_.max_steps);
  PrintPlan(loader, window_count);

  TrainResult result;
  std::vector<geometry::CameraPose> test_predictions;
  if (!resume_ && (test_set_ || HasValidation())) {
    LogRow row;  // the untrained network: a reference point, never a candidate for best.pt
    test_predictions = Evaluate(&row, &result);
    if (IsRoot()) log_.Append(row);
  }

  if (PatienceSpent()) return StopEarly(result);  // a resumed run that had already stopped
  // A resumed run that had already ended: nothing to train, nothing written.
  if (config_.max_steps > 0 && state_.global_step >= config_.max_steps) {
    return Finish(result, TrainResult::Outcome::kReachedMaxSteps,
                  "nothing to do: " + run_dir_.string() + " already stopped after " +
                      std::to_string(state_.global_step) + " steps (max_steps " + std::to_string(config_.max_steps) +
                      "); give a larger --max-steps to train on");
  }
  if (state_.epoch >= LastEpoch(config_)) {
    return Finish(result, TrainResult::Outcome::kFinished,
                  "nothing to do: " + run_dir_.string() + " already finished " + std::to_string(state_.epoch) +
                      " epochs (" + std::to_string(state_.global_step) + " steps); give a larger --epochs to train on");
  }

  while (state_.epoch < LastEpoch(config_)) {
    if (std::optional<TrainResult> stopped = TrainEpoch(loader, total_steps, result)) return *stopped;
    const bool improved = EndEpoch(&result, &test_predictions);
    if (!ModelFinite()) return StopNonFinite(result, std::numeric_limits<double>::quiet_NaN());
    // best.pt before checkpoint.pt: a run killed between the two redoes this epoch and writes
    // the same best.pt again.
    if (improved) SaveTo(BestCheckpointPath(run_dir_));
    SaveTo(CheckpointPath(run_dir_));
    last_saved_step_ = state_.global_step;
    if (PatienceSpent()) return StopEarly(result);
  }

  if (test_set_ && !test_predictions.empty() && IsRoot()) {
    eval::PlotTrajectory(eval::Poses(*train_set_), eval::Poses(*test_set_), test_predictions,
                         run_dir_ / "trajectory.png", title_);
  }
  std::string message =
      "finished " + std::to_string(state_.epoch) + " epochs (" + std::to_string(state_.global_step) + " steps)";
  if (result.test) message += ": test " + ErrorsText(*result.test);
  if (const std::optional<LogRow>& held = selection_.held()) {
    char best[160];
    std::snprintf(best, sizeof(best), "; best.pt from epoch %lld (val median %.3f m, %.2f deg)",
                  static_cast<long long>(held->epoch), held->val_position_m, held->val_orientation_deg);
    message += best;
  }
  return Finish(result, TrainResult::Outcome::kFinished, message);
}

}  // namespace

namespace {

// The keys `config` sets to other values than the defaults: what a rank > 0 was given.
nlohmann::json GivenKeys(const TrainConfig& config) {
  const nlohmann::json defaults = ToJson(TrainConfig{});
  const nlohmann::json values = ToJson(config);
  nlohmann::json given = nlohmann::json::object();
  for (const auto& [key, value] : values.items()) {
    if (defaults.at(key) != value) given[key] = value;
  }
  return given;
}

TrainResult RunInGroup(TrainingGroup& group, const TrainConfig& config, const fs::path& run_dir, bool resume,
                       bool resume_anyway = false) {
  TrainResult result = TrainingRun(config, run_dir, resume, &group, resume_anyway).Run();
  group.Barrier();  // nobody closes its connections while another rank still needs them
  return result;
}

nlohmann::json ReadConfigFile(const fs::path& config_file) {
  std::ifstream in(config_file);
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(config_file.string() + ": " + e.what());
  }
}

// The refit's configuration: the run's, on every training frame, stopped after `epoch`.
TrainConfig RefitConfig(const TrainConfig& config, int64_t epoch) {
  TrainConfig refit = config;
  refit.val_fraction = 0;
  refit.val_recordings.clear();
  refit.early_stop_patience = 0;
  refit.refit = false;
  refit.stop_after_epoch = epoch;
  return refit;
}

// TrainConfig::refit, once `validated` (the run that chose best.pt) has ended: trains
// RefitRunDir(run_dir) to best.pt's epoch and copies its checkpoint to refit.pt. A refit that was
// interrupted goes on from its checkpoint; one made for another epoch (a resume that trained on
// and moved best.pt) starts again.
TrainResult Refit(const TrainConfig& config, const fs::path& run_dir, TrainResult validated) {
  if (!config.refit) return validated;
  if (validated.outcome != TrainResult::Outcome::kFinished &&
      validated.outcome != TrainResult::Outcome::kStoppedEarly) {
    validated.message += "; no refit: the run did not finish";
    return validated;
  }
  if (!validated.best) {
    throw std::runtime_error("refit: " + (run_dir / "log.csv").string() +
                             " names no validated epoch (no evaluation row), so there is no epoch to refit to");
  }
  const int64_t epoch = validated.best->epoch;
  const TrainConfig wanted = RefitConfig(config, epoch);
  const fs::path refit_dir = RefitRunDir(run_dir);
  const fs::path refit_config = refit_dir / kConfigFile;
  if (fs::exists(refit_config)) {
    const TrainConfig made = ApplyStoredJson(ReadConfigFile(refit_config), refit_config.string());
    if (made.stop_after_epoch != wanted.stop_after_epoch || made.epochs != wanted.epochs) {
      if (util::Progress::Enabled()) {
        std::fprintf(stderr, "refit: %s was made for epoch %lld of %d; best.pt is now epoch %lld of %d: again\n",
                     refit_dir.c_str(), static_cast<long long>(made.stop_after_epoch), made.epochs,
                     static_cast<long long>(epoch), wanted.epochs);
      }
      fs::remove(RefitCheckpointPath(run_dir));
      fs::remove_all(refit_dir);
    }
  }
  if (util::Progress::Enabled()) {
    std::fprintf(stderr,
                 "refit: the same network again from step 0 on every training frame, to epoch %lld (best.pt's)\n",
                 static_cast<long long>(epoch));
  }
  const TrainResult refit = fs::exists(refit_config) ? Resume(refit_dir, nlohmann::json::object())
                                                     : TrainingRun(wanted, refit_dir, /*resume=*/false, nullptr).Run();
  if (refit.outcome != TrainResult::Outcome::kFinished) {
    validated.outcome = refit.outcome;
    validated.message += "; refit " + refit_dir.string() + ": " + refit.message;
    return validated;
  }
  util::WriteFileAtomically(RefitCheckpointPath(run_dir),
                            data::ReadText(CheckpointPath(refit_dir)));  // bytes, not text
  validated.refit = TrainResult::Refit{epoch, refit.train, refit.test};
  validated.message += "; refit.pt: every training frame to epoch " + std::to_string(epoch);
  if (refit.test) validated.message += ", test " + ErrorsText(*refit.test);
  return validated;
}

}  // namespace

TrainResult Train(const TrainConfig& config, const fs::path& run_dir, const DistributedSettings& distributed) {
  if (!distributed.enabled())
    return Refit(config, run_dir, TrainingRun(config, run_dir, /*resume=*/false, nullptr).Run());
  if (config.refit) {
    throw std::invalid_argument("refit trains in one process: leave it out of a group's run (--world-size > 1)");
  }
  TrainingGroup group(distributed);
  return RunInGroup(group, AgreeOnConfig(group, config, GivenKeys(config)), run_dir, /*resume=*/false);
}

namespace {

// What a resume may change: what does not change the result (and skip_bad, trainer.h).
const std::set<std::string>& KeysAResumeMayChange() {
  static const std::set<std::string> keys = {"epochs",
                                             "max_steps",
                                             "stop_after_epoch",
                                             "threads",
                                             "device",
                                             "workers",
                                             "data",
                                             "checkpoint_every_steps",
                                             "eval_every_epochs",
                                             "skip_bad",
                                             "early_stop_patience"};
  return keys;
}

// config.json is written once, when the run starts: a checkpoint whose configuration differs from
// it in a key a resume may not change is another run's.
void RequireCheckpointOfThisRun(const fs::path& run_dir, const TrainConfig& checkpoint_config, bool resume_anyway) {
  const fs::path config_file = run_dir / kConfigFile;
  if (!fs::is_regular_file(config_file)) return;
  const nlohmann::json started = ToJson(ApplyStoredJson(ReadConfigFile(config_file), config_file.string()));
  const nlohmann::json checkpoint = ToJson(checkpoint_config);
  for (const auto& [key, value] : checkpoint.items()) {
    if (KeysAResumeMayChange().count(key) != 0 || started.at(key) == value) continue;
    const std::string what = CheckpointPath(run_dir).string() + " has " + key + " = " + value.dump() + " where " +
                             config_file.string() + " has " + started.at(key).dump() + ": it is another run's";
    if (!resume_anyway) {
      throw std::invalid_argument("--resume: " + what + "; give --resume-anyway to go on from it");
    }
    std::fprintf(stderr, "resume: %s; going on from it (--resume-anyway)\n", what.c_str());
    return;
  }
}

}  // namespace

TrainResult Resume(const fs::path& run_dir, const nlohmann::json& overrides, const DistributedSettings& distributed,
                   bool resume_anyway) {
  for (const auto& [key, value] : overrides.items()) {
    if (KeysAResumeMayChange().count(key) == 0) {
      throw std::invalid_argument("--resume: '" + key +
                                  "' cannot change in a resumed run (it would not continue "
                                  "the same training); start a new run instead");
    }
  }
  if (!distributed.enabled()) {
    const fs::path config_file = run_dir / kConfigFile;
    if (!fs::exists(CheckpointPath(run_dir)) && fs::is_regular_file(config_file)) {
      // Stopped before its first checkpoint: nothing to continue, so the run starts again as
      // configured (config.json is written atomically before anything else).
      const nlohmann::json stored = ReadConfigFile(config_file);
      if (util::Progress::Enabled()) {
        std::fprintf(stderr, "resume: %s has no checkpoint yet; starting the run again from step 0\n", run_dir.c_str());
      }
      const TrainConfig config =
          ApplyJson(ApplyStoredJson(stored, config_file.string()), overrides, "--resume overrides");
      return Refit(config, run_dir, TrainingRun(config, run_dir, /*resume=*/false, nullptr).Run());
    }
    const TrainConfig stored = ReadCheckpointConfig(CheckpointPath(run_dir));
    RequireCheckpointOfThisRun(run_dir, stored, resume_anyway);
    const TrainConfig config = ApplyJson(stored, overrides, "--resume overrides");
    return Refit(config, run_dir, TrainingRun(config, run_dir, /*resume=*/true, nullptr, resume_anyway).Run());
  }
  // Only rank 0 reads the run directory; the others get its configuration and state.
  TrainingGroup group(distributed);
  TrainConfig own;
  if (group.is_root()) {
    const TrainConfig stored = ReadCheckpointConfig(CheckpointPath(run_dir));
    RequireCheckpointOfThisRun(run_dir, stored, resume_anyway);
    own = ApplyJson(stored, overrides, "--resume overrides");
    if (own.refit) {
      throw std::invalid_argument("--resume: " + run_dir.string() +
                                  " refits (refit), which trains in one process: resume it without --world-size");
    }
  }
  return RunInGroup(group, AgreeOnConfig(group, own, overrides), run_dir, /*resume=*/true, resume_anyway);
}

data::TrainValidationSplit SplitValidation(const TrainConfig& config, const data::Dataset& train_split) {
  data::ValidationOptions validation;
  validation.fraction = config.val_fraction;
  validation.recordings = config.val_recordings;
  validation.min_frames = config.sequence_length;
  return data::SplitValidation(train_split, validation);
}

std::string ToString(EvalSplit split) {
  switch (split) {
    case EvalSplit::kTrain:
      return "train";
    case EvalSplit::kValidation:
      return "val";
    case EvalSplit::kTest:
      return "test";
    case EvalSplit::kAll:
      return "all";
  }
  return "?";
}

namespace {

// The dataset split an evaluation's frames come from (the validation frames: from the training split).
data::Split DatasetSplit(EvalSplit split) {
  switch (split) {
    case EvalSplit::kTrain:
    case EvalSplit::kValidation:
      return data::Split::kTrain;
    case EvalSplit::kTest:
      return data::Split::kTest;
    case EvalSplit::kAll:
      return data::Split::kAll;
  }
  return data::Split::kTest;
}

}  // namespace

EvalSplit ParseEvalSplit(const std::string& name) {
  for (EvalSplit split : {EvalSplit::kTrain, EvalSplit::kValidation, EvalSplit::kTest, EvalSplit::kAll}) {
    if (name == ToString(split)) return split;
  }
  throw std::invalid_argument("unknown split '" + name + "' (train, val, test, all)");
}

EvalResult Evaluate(const EvalOptions& options) {
  const fs::path checkpoint = SelectCheckpoint(options.run_dir, options.checkpoint);
  TrainConfig config = ReadCheckpointConfig(checkpoint);
  if (!options.data.empty()) config.data = options.data;
  if (!options.device.empty()) config.device = options.device;
  const Engine engine = ConfigureEngine({options.threads, false, config.device});

  if (options.split == EvalSplit::kValidation && checkpoint == RefitCheckpointPath(options.run_dir)) {
    throw std::invalid_argument("eval --split val: " + checkpoint.string() +
                                " trained on the validation frames too; --use validated evaluates best.pt, the "
                                "network they scored");
  }
  if (options.split == EvalSplit::kValidation && !HasValidationSplit(config)) {
    throw std::invalid_argument("eval --split val: the run " + options.run_dir.string() +
                                " has no validation split (its config.json sets neither val_fraction nor "
                                "val_recordings)");
  }

  model::PoseNet model(ModelOptions(config));
  model->to(engine.device);
  const TrainingState state = LoadCheckpoint(checkpoint, model, nullptr, nullptr, engine.device);
  data::LoadOptions load;
  load.skip_bad = options.skip_bad;
  data::Dataset dataset = data::LoadDataset(config.data, DatasetSplit(options.split), config.format, load);
  std::optional<data::Dataset> trained_on;  // kValidation: the frames the run trained on
  if (options.split == EvalSplit::kValidation) {
    data::TrainValidationSplit parts = SplitValidation(config, dataset);
    dataset = std::move(parts.validation);
    trained_on = std::move(parts.train);
  }
  const data::Dataset& loaded = trained_on ? *trained_on : dataset;  // holds the bad frames left out
  ReportSkipped(loaded);
  const std::string split = ToString(options.split);
  const std::vector<geometry::CameraPose> predicted =
      PredictPoses(model, dataset, config, engine.device, "eval " + split);

  EvalResult result;
  result.checkpoint_file = checkpoint;
  result.epochs_trained = state.epoch;
  result.skipped_items = loaded.skipped.size();
  result.summary = eval::Summarize(eval::ComputeFrameErrors(eval::Poses(dataset), predicted));
  result.shared_offset = eval::ComputeSharedOffset(eval::Poses(dataset), predicted);
  const fs::path frames_csv = options.run_dir / ("eval_" + split + "_frames.csv");
  eval::WriteFrameCsv(frames_csv, dataset, predicted);
  const fs::path summary_json = options.run_dir / ("eval_" + split + ".json");
  nlohmann::json summary = eval::ToJson(result.summary);
  summary["split"] = split;
  summary["data"] = config.data;
  summary["checkpoint"] = checkpoint.filename().string();
  summary["epochs_trained"] = state.epoch;
  summary["global_step"] = state.global_step;
  summary["skipped_items"] = loaded.skipped.size();
  summary["shared_offset"] = eval::ToJson(result.shared_offset);
  if (options.baselines) {
    if (trained_on) {
      result.baselines = eval::ComputeBaselines(*trained_on, dataset);
    } else {
      const data::Dataset train_split = data::LoadDataset(config.data, data::Split::kTrain, config.format, load);
      result.baselines = eval::ComputeBaselines(train_split, dataset);
      if (HasValidationSplit(config)) {
        result.baselines_trained_on = eval::ComputeBaselines(SplitValidation(config, train_split).train, dataset);
        summary["baselines_trained_on"] = eval::ToJson(*result.baselines_trained_on);
      }
    }
    summary["baselines"] = eval::ToJson(*result.baselines);
  }
  util::WriteFileAtomically(summary_json, summary.dump(2) + "\n");
  result.files = {frames_csv, summary_json};

  data::LoadOptions labels_only;
  labels_only.require_images = false;
  labels_only.skip_bad = options.skip_bad;
  const data::Dataset train_set =
      trained_on ? *trained_on : data::LoadDataset(config.data, data::Split::kTrain, config.format, labels_only);
  const fs::path trajectory = options.run_dir / ("trajectory_" + split + ".png");
  eval::PlotTrajectory(eval::Poses(train_set), eval::Poses(dataset), predicted, trajectory,
                       RunTitle(config) + ", " + split + " split");
  result.files.push_back(trajectory);
  const fs::path log_csv = options.run_dir / "log.csv";
  if (fs::exists(log_csv)) {
    RunLog log(log_csv);
    log.Load(std::numeric_limits<int64_t>::max());
    PlotCurves(log, options.run_dir, RunTitle(config));
    result.files.push_back(options.run_dir / "error_curves.png");
  }
  return result;
}

}  // namespace kestrel::train
