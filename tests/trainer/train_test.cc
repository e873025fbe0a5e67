// Training end to end on 16 real frames (7scenes-redkitchen, seq-01 frames 0, 8, ..., 120, as
// a pose list whose train and test splits are the same frames): a small network overfits them
// with each head and loss; a resumed run continues bit for bit; a diverging run stops on its
// non-finite loss and keeps its last good checkpoint; evaluation writes its files.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <sstream>

#include <dlfcn.h>
#include <unistd.h>

#include <torch/torch.h>

#include "trainer/data/batch_loader.h"
#include "trainer/data/dataset.h"
#include "trainer/train/checkpoint.h"
#include "trainer/train/engine.h"
#include "trainer/train/lr_schedule.h"
#include "trainer/train/predictor.h"
#include "trainer/train/run_log.h"
#include "trainer/train/trainer.h"

namespace kestrel::train {
namespace {

namespace fs = std::filesystem;

fs::path TestRoot() { return fs::temp_directory_path() / ("kestrel_train_test_" + std::to_string(getpid())); }

fs::path TempDir(const std::string& name) {
  const fs::path dir = TestRoot() / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// Removes this process's run directories when the tests are done.
class RemoveTestRoot : public ::testing::Environment {
 public:
  void TearDown() override { fs::remove_all(TestRoot()); }
};
const ::testing::Environment* const kRemoveTestRoot = ::testing::AddGlobalTestEnvironment(new RemoveTestRoot);

// 16 frames of redkitchen seq-01 as a pose list (absolute image paths), both splits.
const fs::path& SixteenFrames() {
  static const fs::path dir = [] {
    const char* shared = std::getenv("KESTREL_SHARED_DATA");
    if (shared == nullptr) throw std::runtime_error("KESTREL_SHARED_DATA is not set");
    const data::Dataset kitchen = data::LoadDataset(fs::path(shared) / "7scenes-redkitchen", data::Split::kTrain);
    const fs::path out = TempDir("sixteen");
    std::ofstream train(out / "poses_train.txt");
    train.precision(9);
    for (size_t i = 0; i < 128; i += 8) {
      const data::FrameRecord& f = kitchen.frames.at(i);
      const Eigen::Quaterniond& q = f.pose.orientation;
      train << fs::absolute(f.image).string() << " " << f.pose.position.x() << " " << f.pose.position.y() << " "
            << f.pose.position.z() << " " << q.w() << " " << q.x() << " " << q.y() << " " << q.z() << "\n";
    }
    train.close();
    fs::copy_file(out / "poses_train.txt", out / "poses_test.txt");
    return out;
  }();
  return dir;
}

TrainConfig SmallConfig() {
  TrainConfig c;
  c.data = SixteenFrames().string();
  c.format = data::DatasetFormat::kPoseList;
  c.input.width = 64;
  c.input.height = 64;
  c.width_multiplier = 0.25;
  c.fc_features = 256;
  c.dropout = 0;
  c.batch_size = 8;
  c.learning_rate = 1e-3;
  c.threads = 1;  // one thread: fast on a loaded machine, and one reduction order
  c.workers = 1;
  return c;
}

// SmallConfig with a validation split (the last 4 of the 16 frames) and a rate that moves it.
TrainConfig ValidatedConfig(int epochs) {
  TrainConfig c = SmallConfig();
  c.val_fraction = 0.25;
  c.epochs = epochs;
  c.learning_rate = 3e-3;
  return c;
}

// log.csv as rows of column -> value (NaN for an empty cell).
std::vector<std::map<std::string, double>> ReadLog(const fs::path& run_dir) {
  std::ifstream in(run_dir / "log.csv");
  std::string line;
  std::getline(in, line);
  std::vector<std::string> header;
  std::stringstream header_stream(line);
  for (std::string cell; std::getline(header_stream, cell, ',');) header.push_back(cell);
  std::vector<std::map<std::string, double>> rows;
  while (std::getline(in, line)) {
    std::map<std::string, double> row;
    std::stringstream stream(line);
    std::string cell;
    for (const std::string& column : header) {
      if (!std::getline(stream, cell, ',')) cell.clear();
      row[column] = cell.empty() ? NAN : std::stod(cell);
    }
    rows.push_back(row);
  }
  return rows;
}

struct OverfitCase {
  const char* name;
  model::HeadKind head;
  LossKind loss;
};

class OverfitTest : public ::testing::TestWithParam<OverfitCase> {};

TEST_P(OverfitTest, SmallNetworkOverfitsSixteenFrames) {
  TrainConfig config = SmallConfig();
  config.head = GetParam().head;
  config.loss = GetParam().loss;
  config.beta = 3;  // 16 frames spread over ~0.5 m and ~30 deg
  if (config.head == model::HeadKind::kLstm) config.sequence_length = 3;
  config.epochs = 40;
  config.eval_every_epochs = 40;  // the untrained network (row 0) and the trained one
  const fs::path run = TempDir(std::string("overfit_") + GetParam().name);
  const TrainResult result = Train(config, run);
  ASSERT_EQ(result.outcome, TrainResult::Outcome::kFinished) << result.message;

  const auto rows = ReadLog(run);
  ASSERT_EQ(rows.size(), 41u);
  const double initial_position = rows.front().at("test_median_position_m");
  const double initial_orientation = rows.front().at("test_median_orientation_deg");
  const double final_position = rows.back().at("test_median_position_m");
  const double final_orientation = rows.back().at("test_median_orientation_deg");
  EXPECT_LT(final_position, 0.5 * initial_position) << initial_position << " m before";
  EXPECT_LT(final_orientation, 0.1 * initial_orientation) << initial_orientation << " deg before";
  EXPECT_LT(final_orientation, 5.0);
  ASSERT_TRUE(result.test.has_value());
  EXPECT_EQ(result.test->frames, 16);
  EXPECT_NEAR(result.test->median_position_m, final_position, 1e-5 * final_position);  // log.csv: 6 digits
  EXPECT_TRUE(fs::exists(run / "error_curves.png"));
  EXPECT_TRUE(fs::exists(run / "trajectory.png"));
  // The learnable loss trains sx and sq; the beta loss has none.
  EXPECT_EQ(std::isnan(rows.back().at("sx")), config.loss == LossKind::kBeta);
}

INSTANTIATE_TEST_SUITE_P(HeadsAndLosses, OverfitTest,
                         ::testing::Values(OverfitCase{"fc_learnable", model::HeadKind::kFc, LossKind::kLearnable},
                                           OverfitCase{"fc_beta", model::HeadKind::kFc, LossKind::kBeta},
                                           OverfitCase{"lstm_learnable", model::HeadKind::kLstm, LossKind::kLearnable},
                                           OverfitCase{"lstm_beta", model::HeadKind::kLstm, LossKind::kBeta}),
                         [](const auto& info) { return std::string(info.param.name); });

// The predictor (backbone once per frame, then the head) gives what forward() gives for the
// same frames, the position frame included: a far offset and a large scale, as outdoors.
class PredictorTest : public ::testing::TestWithParam<model::HeadKind> {};

TEST_P(PredictorTest, EqualsForwardWithThePositionFrame) {
  TrainConfig config = SmallConfig();
  config.head = GetParam();
  config.sequence_length = config.head == model::HeadKind::kLstm ? 3 : 1;
  torch::manual_seed(3);
  model::PoseNet net(ModelOptions(config));
  net->SetPositionFrame(torch::tensor({120.0f, -45.0f, 30.0f}), 55.0);
  net->eval();
  const data::Dataset dataset = data::LoadDataset(config.data, data::Split::kTest, config.format);
  const std::vector<geometry::CameraPose> predicted = PredictPoses(net, dataset, config, torch::kCPU);
  ASSERT_EQ(predicted.size(), dataset.frames.size());

  data::LoaderOptions options;
  options.batch_size = static_cast<int>(dataset.frames.size());
  options.shuffle = false;
  options.workers = 0;
  options.random_crop = false;
  options.input = config.input;
  data::BatchLoader loader(dataset, data::MakeSequences(dataset, 1, 1), options);
  loader.StartEpoch(0);
  data::Batch batch;
  ASSERT_TRUE(loader.Next(&batch));
  const torch::Tensor frames =
      torch::from_blob(batch.images.data(), {batch.batch, batch.height, batch.width, batch.channels}, torch::kChar)
          .clone();
  torch::NoGradGuard no_grad;
  const int length = config.sequence_length;
  for (int64_t t = length - 1; t < batch.batch; ++t) {
    // The window of L frames that ends at t; its last step is frame t's pose.
    const model::PoseNetOutput out = net->forward(frames.slice(0, t - length + 1, t + 1).unsqueeze(0));
    const torch::Tensor position = out.pose.position[0][length - 1];
    const size_t frame = batch.frames[t].frame_index;
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(predicted[frame].position[i], position[i].item<double>(), 1e-3) << "frame " << frame;
    }
    EXPECT_GT(predicted[frame].position.norm(), 50.0) << "the offset was not applied";
  }
}

INSTANTIATE_TEST_SUITE_P(Heads, PredictorTest, ::testing::Values(model::HeadKind::kFc, model::HeadKind::kLstm),
                         [](const auto& info) { return info.param == model::HeadKind::kFc ? "fc" : "lstm"; });

// Everything the checkpoint restores, as named tensors on the CPU.
std::map<std::string, torch::Tensor> CheckpointTensors(const fs::path& run) {
  const TrainConfig config = ReadCheckpointConfig(CheckpointPath(run));
  model::PoseNet model(ModelOptions(config));
  PoseLoss loss(LossOptions(config));
  LoadCheckpoint(CheckpointPath(run), model, &loss, nullptr, torch::kCPU);
  std::map<std::string, torch::Tensor> tensors;
  for (const auto& p : model->named_parameters()) tensors[p.key()] = p.value().clone();
  for (const auto& b : model->named_buffers()) tensors[b.key()] = b.value().clone();
  for (const auto& p : loss->named_parameters()) tensors["loss." + p.key()] = p.value().clone();
  return tensors;
}

TEST(ResumeTest, ResumedRunEqualsUninterruptedRun) {
  TrainConfig config = SmallConfig();
  config.head = model::HeadKind::kLstm;  // every random draw: dropout, rotations, shuffling
  config.sequence_length = 3;
  config.aux_heads = true;
  config.dropout = 0.5;
  config.augment_rotation_deg = 20;
  config.epochs = 3;  // 14 windows x 2 (rotated copies) = 4 steps per epoch
  config.eval_every_epochs = 0;
  config.max_steps = 7;
  // The schedule and the clipping are functions of the step: a resume sets the same rates.
  config.lr_schedule = LrSchedule::kCosine;
  config.lr_warmup_steps = 2;
  config.grad_clip_norm = 1.0;
  config.weight_decay = 1e-3;  // two parameter groups in Adam's stored state

  const fs::path straight = TempDir("straight");
  ASSERT_EQ(Train(config, straight).outcome, TrainResult::Outcome::kReachedMaxSteps);

  const fs::path interrupted = TempDir("interrupted");
  config.max_steps = 3;  // stops inside epoch 1
  const TrainResult first = Train(config, interrupted);
  ASSERT_EQ(first.outcome, TrainResult::Outcome::kReachedMaxSteps);
  EXPECT_EQ(first.global_step, 3);
  const TrainResult second = Resume(interrupted, {{"max_steps", 7}});
  ASSERT_EQ(second.outcome, TrainResult::Outcome::kReachedMaxSteps) << second.message;
  EXPECT_EQ(second.global_step, 7);

  const auto want = CheckpointTensors(straight);
  const auto got = CheckpointTensors(interrupted);
  ASSERT_EQ(want.size(), got.size());
  int compared = 0;
  for (const auto& [name, tensor] : want) {
    ASSERT_TRUE(got.count(name)) << name;
    EXPECT_TRUE(torch::equal(tensor, got.at(name))) << name << " differs after resuming";
    ++compared;
  }
  EXPECT_GT(compared, 300);
  // ... and training did change them: the same seed gives the initial weights.
  torch::manual_seed(config.seed);
  model::PoseNet untrained(ModelOptions(config));
  EXPECT_FALSE(
      torch::equal(want.at("backbone.conv1.conv.weight"), untrained->named_parameters()["backbone.conv1.conv.weight"]));

  EXPECT_THROW(Resume(interrupted, {{"learning_rate", 0.1}}), std::invalid_argument);
}

TEST(OptimizerTest, WeightDecayShrinksOnlyTheMatrices) {
  TrainConfig config = SmallConfig();
  config.head = model::HeadKind::kLstm;
  model::PoseNet model(ModelOptions(config));
  PoseLoss loss(LossOptions(config));
  std::set<const void*> matrices, others;
  for (const torch::Tensor& p : model->parameters()) (p.dim() >= 2 ? matrices : others).insert(p.data_ptr());
  for (const torch::Tensor& p : loss->parameters()) others.insert(p.data_ptr());
  ASSERT_EQ(loss->parameters().size(), 2u);  // sx, sq

  // Without decay: one group, the model's parameters and then the loss's, in the order checkpoints store.
  const auto plain = MakeOptimizer(config, model, loss);
  ASSERT_EQ(plain->param_groups().size(), 1u);
  const std::vector<torch::Tensor>& all = plain->param_groups()[0].params();
  ASSERT_EQ(all.size(), matrices.size() + others.size());
  EXPECT_EQ(all.back().data_ptr(), loss->parameters().back().data_ptr());
  EXPECT_EQ(all.front().data_ptr(), model->parameters().front().data_ptr());

  config.weight_decay = 5e-4;
  const auto decayed = MakeOptimizer(config, model, loss);
  ASSERT_EQ(decayed->param_groups().size(), 2u);
  auto decay_of = [](const torch::optim::OptimizerParamGroup& g) {
    return static_cast<const torch::optim::AdamOptions&>(g.options()).weight_decay();
  };
  EXPECT_EQ(decay_of(decayed->param_groups()[0]), 5e-4);
  EXPECT_EQ(decay_of(decayed->param_groups()[1]), 0);
  std::set<const void*> got_matrices, got_others;
  for (const torch::Tensor& p : decayed->param_groups()[0].params()) got_matrices.insert(p.data_ptr());
  for (const torch::Tensor& p : decayed->param_groups()[1].params()) got_others.insert(p.data_ptr());
  EXPECT_EQ(got_matrices, matrices);  // every conv, LSTM and linear weight
  EXPECT_EQ(got_others, others);      // biases, BatchNorm, sx and sq
  EXPECT_GT(matrices.size(), 50u);
  EXPECT_GT(others.size(), 50u);
}

TEST(ResumeTest, NewRunRefusesADirectoryWithARun) {
  TrainConfig config = SmallConfig();
  config.max_steps = 1;
  config.eval_every_epochs = 0;
  const fs::path run = TempDir("twice");
  Train(config, run);
  EXPECT_THROW(Train(config, run), std::invalid_argument);
}

TEST(NonFiniteLossTest, DivergingRunStopsAndKeepsItsLastGoodCheckpoint) {
  TrainConfig config = SmallConfig();
  config.learning_rate = 1e30;  // the first step throws the weights to ~1e30, the next loss is not finite
  config.epochs = 5;
  config.eval_every_epochs = 0;
  config.checkpoint_every_steps = 1;
  const fs::path run = TempDir("diverging");
  const TrainResult result = Train(config, run);
  ASSERT_EQ(result.outcome, TrainResult::Outcome::kNonFiniteLoss);
  EXPECT_NE(result.message.find("last good checkpoint"), std::string::npos) << result.message;
  EXPECT_LT(result.global_step, 10);
  const auto tensors = CheckpointTensors(run);
  for (const auto& [name, tensor] : tensors) {
    EXPECT_TRUE(torch::isfinite(tensor).all().item<bool>()) << name;
  }
}

TEST(EvaluateTest, WritesFramesSummaryAndPlots) {
  TrainConfig config = SmallConfig();
  config.epochs = 2;
  config.eval_every_epochs = 1;
  const fs::path run = TempDir("evaluate");
  ASSERT_EQ(Train(config, run).outcome, TrainResult::Outcome::kFinished);
  EvalOptions options;
  options.run_dir = run;
  options.threads = 1;
  options.baselines = true;
  const EvalResult result = Evaluate(options);
  EXPECT_EQ(result.summary.frames, 16);
  // One shift shared by all frames is never longer than the mean error.
  EXPECT_LE(result.shared_offset.position_m.norm(), result.summary.mean_position_m + 1e-9);
  ASSERT_TRUE(result.baselines);
  EXPECT_LE(result.baselines->nearest_pose_bound.median_position_m,
            result.baselines->nearest_thumbnail.median_position_m);
  EXPECT_EQ(result.epochs_trained, 2);
  options.split = EvalSplit::kValidation;
  EXPECT_THROW(Evaluate(options), std::invalid_argument) << "the run has no validation split";
  for (const char* file : {"eval_test_frames.csv", "eval_test.json", "trajectory_test.png", "error_curves.png"}) {
    EXPECT_TRUE(fs::exists(run / file)) << file;
  }
  // The evaluation predicts what training's last evaluation predicted.
  const auto rows = ReadLog(run);
  EXPECT_NEAR(result.summary.median_position_m, rows.back().at("test_median_position_m"), 1e-5);
  std::ifstream json_file(run / "eval_test.json");
  const nlohmann::json summary = nlohmann::json::parse(json_file);
  for (const char* key : {"frames", "median_position_m", "median_orientation_deg", "mean_position_m",
                          "mean_orientation_deg", "within_025m_2deg", "within_05m_5deg", "within_5m_10deg"}) {
    EXPECT_TRUE(summary.contains(key)) << key;
  }
  EXPECT_EQ(summary.at("shared_offset").at("position_m").size(), 3u);
  for (const char* key : {"mean_pose", "nearest_thumbnail", "nearest_pose_bound"}) {
    EXPECT_EQ(summary.at("baselines").at(key).at("frames"), 16) << key;
  }
}

// A run with a validation split keeps best.pt (by default the lowest validation score, never the test
// split's), stops when the score stops improving, and eval / a resume follow it.
TEST(ValidationTest, BestCheckpointIsTheLowestValidationScoreAndPatienceStopsTheRun) {
  TrainConfig config = ValidatedConfig(12);
  config.early_stop_patience = 2;
  const fs::path run = TempDir("validation");
  const TrainResult result = Train(config, run);
  // With this seed the score is best at epoch 3 and worse at 4 and 5 (one thread: repeatable).
  ASSERT_EQ(result.outcome, TrainResult::Outcome::kStoppedEarly) << result.message;
  ASSERT_TRUE(result.best.has_value());
  ASSERT_TRUE(fs::exists(run / "best.pt"));

  const auto rows = ReadLog(run);
  ASSERT_GE(rows.size(), 2u);
  EXPECT_TRUE(std::isfinite(rows.front().at("val_score")));  // the untrained network, for reference
  size_t best = 1;
  for (size_t i = 1; i < rows.size(); ++i) {
    ASSERT_TRUE(std::isfinite(rows[i].at("val_score"))) << "epoch " << i;
    EXPECT_TRUE(std::isfinite(rows[i].at("learning_rate"))) << "epoch " << i;
    if (rows[i].at("val_score") < rows[best].at("val_score")) best = i;
  }
  EXPECT_EQ(result.best->epoch, static_cast<int64_t>(best));
  const size_t last = rows.size() - 1;
  EXPECT_EQ(last - best, 2u) << "patience 2 stops two evaluations after the best";
  EXPECT_LT(last, 12u);
  EXPECT_NE(result.message.find("stopped early"), std::string::npos) << result.message;

  // 12 training frames, 4 validation frames: the training epochs saw only the 12.
  EvalOptions options;
  options.run_dir = run;
  options.threads = 1;
  const EvalResult best_eval = Evaluate(options);
  EXPECT_EQ(best_eval.checkpoint_file.filename(), "best.pt");
  EXPECT_EQ(best_eval.epochs_trained, result.best->epoch);
  EXPECT_NEAR(best_eval.summary.median_position_m, rows[best].at("test_median_position_m"), 1e-5);
  options.checkpoint = CheckpointChoice::kLast;
  const EvalResult last_eval = Evaluate(options);
  EXPECT_EQ(last_eval.checkpoint_file.filename(), "checkpoint.pt");
  EXPECT_NEAR(last_eval.summary.median_position_m, rows[last].at("test_median_position_m"), 1e-5);
  // The validation split eval predicts is the one that chose best.pt, without the frames trained on.
  options.split = EvalSplit::kValidation;
  options.checkpoint = CheckpointChoice::kBest;
  options.baselines = true;
  const EvalResult val_eval = Evaluate(options);
  EXPECT_EQ(val_eval.summary.frames, 4);
  EXPECT_NEAR(val_eval.summary.median_position_m, rows[best].at("val_median_position_m"), 1e-5);
  EXPECT_NEAR(val_eval.summary.median_orientation_deg, rows[best].at("val_median_orientation_deg"), 1e-4);
  ASSERT_TRUE(val_eval.baselines);
  EXPECT_GT(val_eval.baselines->nearest_pose_bound.median_position_m, 0) << "a validation frame was trained on";
  EXPECT_TRUE(fs::exists(run / "eval_val.json"));
  options.split = EvalSplit::kTest;

  // A resumed run that had stopped stays stopped, with the same best.
  const TrainResult resumed = Resume(run, {{"epochs", 14}});
  EXPECT_EQ(resumed.outcome, TrainResult::Outcome::kStoppedEarly) << resumed.message;
  EXPECT_EQ(resumed.global_step, result.global_step);
  ASSERT_TRUE(resumed.best.has_value());
  EXPECT_EQ(resumed.best->epoch, result.best->epoch);
}

// --val-selection within-error: best.pt is the latest epoch whose score is within the lowest
// score's standard error (log.csv's val_score_se), the file eval loads is that epoch's, and a
// resume replays the log to the same choice.
TEST(ValidationTest, WithinErrorKeepsTheLatestEpochInsideTheLowestScoresBand) {
  TrainConfig config = ValidatedConfig(8);
  config.val_selection = ValSelection::kWithinError;
  const fs::path run = TempDir("within-error");
  const TrainResult result = Train(config, run);
  ASSERT_EQ(result.outcome, TrainResult::Outcome::kFinished) << result.message;
  ASSERT_TRUE(result.best.has_value());

  const auto rows = ReadLog(run);
  ASSERT_EQ(rows.size(), 9u);
  size_t lowest = 1, held = 1;
  for (size_t i = 1; i < rows.size(); ++i) {
    const double score = rows[i].at("val_score"), se = rows[i].at("val_score_se");
    ASSERT_TRUE(std::isfinite(score) && std::isfinite(se)) << "epoch " << i;
    EXPECT_GT(se, 0) << "4 validation frames with different errors";
    if (score < rows[lowest].at("val_score")) lowest = i;
    if (score <= rows[lowest].at("val_score") + rows[lowest].at("val_score_se")) held = i;
  }
  EXPECT_EQ(result.best->epoch, static_cast<int64_t>(held));
  // With this seed (one thread: repeatable) the lowest score is epoch 5's and epochs 6 to 8 are
  // inside its band, so the two rules keep different files.
  EXPECT_GT(held, lowest);

  EvalOptions options;
  options.run_dir = run;
  options.threads = 1;
  const EvalResult best_eval = Evaluate(options);
  EXPECT_EQ(best_eval.epochs_trained, static_cast<int64_t>(held));
  EXPECT_NEAR(best_eval.summary.median_position_m, rows[held].at("test_median_position_m"), 1e-5);

  const TrainResult resumed = Resume(run, {{"epochs", 8}});
  ASSERT_TRUE(resumed.best.has_value());
  EXPECT_EQ(resumed.best->epoch, result.best->epoch);
}

std::string FileBytes(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// refit: once the validated run has ended, the same configuration trains again from step 0 on
// all 16 frames, on the whole schedule, and stops at best.pt's epoch; refit.pt is what eval
// uses, --use validated is best.pt; a resume of the finished run trains nothing, and a refit
// killed before its first checkpoint goes again to the same network.
TEST(ValidationTest, RefitTrainsEveryFrameToTheValidatedEpoch) {
  TrainConfig config = ValidatedConfig(6);
  config.lr_schedule = LrSchedule::kCosine;
  config.refit = true;
  const fs::path run = TempDir("refit");
  const TrainResult result = Train(config, run);
  ASSERT_EQ(result.outcome, TrainResult::Outcome::kFinished) << result.message;
  ASSERT_TRUE(result.best.has_value());
  ASSERT_TRUE(result.refit.has_value());
  const int64_t epoch = result.best->epoch;
  EXPECT_EQ(result.refit->epoch, epoch);
  ASSERT_TRUE(result.refit->test.has_value());
  ASSERT_TRUE(fs::exists(run / "refit.pt"));

  const TrainConfig refit = ReadCheckpointConfig(run / "refit.pt");
  EXPECT_EQ(refit.val_fraction, 0);
  EXPECT_FALSE(refit.refit);
  EXPECT_EQ(refit.stop_after_epoch, epoch);
  EXPECT_EQ(refit.epochs, 6);
  const auto rows = ReadLog(run / "refit");
  ASSERT_EQ(rows.size(), static_cast<size_t>(epoch) + 1);
  EXPECT_TRUE(std::isnan(rows.back().at("val_score"))) << "the refit has no validation split";
  const int64_t steps_per_epoch = static_cast<int64_t>(rows.back().at("global_step")) / epoch;
  EXPECT_EQ(steps_per_epoch, 2) << "16 frames in batches of 8";
  // The 6-epoch schedule cut short: the last rate is that schedule's there, above the final rate
  // a schedule of `epoch` epochs would end at.
  EXPECT_NEAR(rows.back().at("learning_rate"), LearningRateAt(refit, steps_per_epoch * epoch - 1, steps_per_epoch),
              1e-7);  // log.csv's six digits
  if (epoch < 6) {
    EXPECT_GT(rows.back().at("learning_rate"), 1.5 * config.lr_final_ratio * config.learning_rate);
  }

  EvalOptions options;
  options.run_dir = run;
  options.threads = 1;
  options.baselines = true;
  const EvalResult refit_eval = Evaluate(options);
  EXPECT_EQ(refit_eval.checkpoint_file.filename(), "refit.pt");
  EXPECT_EQ(refit_eval.epochs_trained, epoch);
  EXPECT_NEAR(refit_eval.summary.median_position_m, result.refit->test->median_position_m, 1e-5);
  EXPECT_TRUE(refit_eval.baselines.has_value());
  EXPECT_FALSE(refit_eval.baselines_trained_on.has_value()) << "refit.pt trained on every frame";
  options.checkpoint = CheckpointChoice::kValidated;
  const EvalResult validated_eval = Evaluate(options);
  EXPECT_EQ(validated_eval.checkpoint_file.filename(), "best.pt");
  // The test frames are the training frames here: a lookup among all of them finds each, one
  // among the 12 best.pt trained on misses the 4 validation frames.
  ASSERT_TRUE(validated_eval.baselines && validated_eval.baselines_trained_on);
  EXPECT_EQ(validated_eval.baselines->nearest_pose_bound.mean_position_m, 0);
  EXPECT_GT(validated_eval.baselines_trained_on->nearest_pose_bound.mean_position_m, 0);
  options.baselines = false;
  options.split = EvalSplit::kValidation;
  EXPECT_EQ(Evaluate(options).summary.frames, 4);
  options.checkpoint = CheckpointChoice::kBest;
  EXPECT_THROW(Evaluate(options), std::invalid_argument) << "refit.pt trained on the validation frames";
  options.split = EvalSplit::kTest;

  const std::string refit_bytes = FileBytes(run / "refit.pt");
  const TrainResult resumed = Resume(run, nlohmann::json::object());
  EXPECT_EQ(resumed.outcome, TrainResult::Outcome::kFinished) << resumed.message;
  EXPECT_EQ(resumed.global_step, result.global_step);
  ASSERT_TRUE(resumed.refit.has_value());
  EXPECT_EQ(resumed.refit->epoch, epoch);
  EXPECT_EQ(FileBytes(run / "refit.pt"), refit_bytes) << "nothing was trained again";

  fs::remove(run / "refit.pt");
  fs::remove(run / "refit" / "checkpoint.pt");
  const TrainResult again = Resume(run, nlohmann::json::object());
  ASSERT_TRUE(again.refit.has_value()) << again.message;
  EXPECT_NEAR(Evaluate(options).summary.median_position_m, refit_eval.summary.median_position_m, 1e-6);
}

TEST(ValidationTest, RefitNeedsAValidationSplitAndOneProcess) {
  TrainConfig config = SmallConfig();
  config.refit = true;
  try {
    Validate(config);
    ADD_FAILURE() << "refit without a validation split";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("refit"), std::string::npos) << e.what();
  }
  config.val_fraction = 0.25;
  DistributedSettings group;
  group.world_size = 2;
  EXPECT_THROW(Train(config, TempDir("refit-group"), group), std::invalid_argument);
}

TEST(CheckpointChoiceTest, NamesRoundTripAndBestFallsBackInOrder) {
  for (CheckpointChoice choice : {CheckpointChoice::kBest, CheckpointChoice::kValidated, CheckpointChoice::kLast}) {
    EXPECT_EQ(ParseCheckpointChoice(ToString(choice)), choice);
  }
  EXPECT_THROW(ParseCheckpointChoice("refit"), std::invalid_argument);
  const fs::path run = TempDir("choices");
  EXPECT_THROW(SelectCheckpoint(run, CheckpointChoice::kBest), std::runtime_error);
  std::ofstream(run / "checkpoint.pt") << "x";
  EXPECT_EQ(SelectCheckpoint(run, CheckpointChoice::kBest).filename(), "checkpoint.pt");
  std::ofstream(run / "best.pt") << "x";
  EXPECT_EQ(SelectCheckpoint(run, CheckpointChoice::kBest).filename(), "best.pt");
  std::ofstream(run / "refit.pt") << "x";
  EXPECT_EQ(SelectCheckpoint(run, CheckpointChoice::kBest).filename(), "refit.pt");
  EXPECT_EQ(SelectCheckpoint(run, CheckpointChoice::kValidated).filename(), "best.pt");
  EXPECT_EQ(SelectCheckpoint(run, CheckpointChoice::kLast).filename(), "checkpoint.pt");
}

TEST(RunLogTest, ReadsAnOlderLogWithoutTheValidationColumns) {
  const fs::path dir = TempDir("old_log");
  {
    std::ofstream old(dir / "log.csv");
    old << "epoch,global_step,train_loss,train_median_position_m,train_median_orientation_deg,"
           "test_median_position_m,test_median_orientation_deg,test_mean_position_m,test_mean_orientation_deg,"
           "seconds,images_per_second,data_wait_share,sx,sq\n"
        << "0,0,,,,0.79,108.6,0.8,110,,,,,\n"
        << "1,112,1.5,0.316,20,0.523,12.6,0.6,13,120,30,0.01,-0.1,-3\n";
  }
  const std::vector<LogRow> rows = ReadRunLog(dir / "log.csv");
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_DOUBLE_EQ(rows[1].test_position_m, 0.523);
  EXPECT_DOUBLE_EQ(rows[1].sq, -3);
  EXPECT_TRUE(std::isnan(rows[1].val_score));
  EXPECT_TRUE(std::isnan(rows[1].learning_rate));
  {
    std::ofstream bad(dir / "log.csv");
    bad << "epoch,global_step,train_loss,colour\n1,2,3,4\n";
  }
  try {
    ReadRunLog(dir / "log.csv");
    FAIL() << "an unknown column was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("unknown column 'colour'"), std::string::npos) << e.what();
  }
}

TEST(EngineTest, SetsLibtorchThreadsAndOneOpenBlasThread) {
  const Engine engine = ConfigureEngine({2, false, "cpu"});
  EXPECT_EQ(engine.threads, 2);
  EXPECT_EQ(torch::get_num_threads(), 2);
  using GetThreads = int (*)();
  if (auto get = reinterpret_cast<GetThreads>(dlsym(RTLD_DEFAULT, "openblas_get_num_threads"))) {
    EXPECT_EQ(get(), 1);
  }
  if (!torch::cuda::is_available()) {
    try {
      ConfigureEngine({1, false, "cuda"});
      FAIL() << "cuda accepted without CUDA";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("no usable CUDA"), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(ConfigureEngine({1, false, "gpu0"}), std::invalid_argument);
  ConfigureEngine({1, false, "cpu"});
  EXPECT_EQ(torch::get_num_threads(), 1);
}

TEST(TrainConfigTest, RoundTripsThroughJsonAndNamesBadKeys) {
  TrainConfig config = SmallConfig();
  config.head = model::HeadKind::kLstm;
  config.sequence_length = 5;
  config.loss_norm = LossNorm::kL2;
  config.pretrained_mean = {0.5f, 0.5f, 0.5f};
  const nlohmann::json json = ToJson(config);
  EXPECT_EQ(ToJson(ApplyJson(TrainConfig{}, json, "test")), json);
  try {
    ApplyJson(TrainConfig{}, {{"learning_rat", 0.1}}, "run.json");
    FAIL() << "unknown key accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("run.json: unknown key 'learning_rat'"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ApplyJson(TrainConfig{}, {{"batch_size", 2.5}}, "run.json"), std::invalid_argument);
  EXPECT_THROW(ApplyJson(TrainConfig{}, {{"head", "transformer"}}, "run.json"), std::invalid_argument);
  TrainConfig fc_window = config;
  fc_window.head = model::HeadKind::kFc;
  EXPECT_THROW(Validate(fc_window), std::invalid_argument);
}

// Every floating-point key, lists included, refuses infinity and NaN naming the key and the
// source: such a value would otherwise be stored as null in config.json and the checkpoint.
TEST(TrainConfigTest, NonFiniteValuesAreRefusedNamingTheKey) {
  const double inf = std::numeric_limits<double>::infinity();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (const auto& [key, value] :
       std::vector<std::pair<std::string, nlohmann::json>>{{"width_multiplier", inf},
                                                           {"learning_rate", -inf},
                                                           {"sx_init", nan},
                                                           {"intrinsics", {500.0, 500.0, inf, 240.0}},
                                                           {"input_mean", {0.5, nan, 0.5}}}) {
    try {
      ApplyJson(TrainConfig{}, {{key, value}}, "run.json");
      FAIL() << key << " accepted " << value;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("run.json: key '" + key + "': must be a finite number, not "),
                std::string::npos)
          << e.what();
    }
  }
  EXPECT_EQ(ApplyJson(TrainConfig{}, {{"width_multiplier", 0.5}}, "run.json").width_multiplier, 0.5);
}

TEST(EngineTest, RefusesMoreThreadsThanCores) {
  try {
    ConfigureEngine({1000, false, "cpu"});
    FAIL() << "1000 threads accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("threads 1000: this process may use"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ConfigureEngine({-1, false, "cpu"}), std::invalid_argument);
}

// New runs take the area rule; a configuration stored before input_resample existed meant bilinear
// (its network was trained on bilinear input), and reading it back must keep that.
TEST(TrainConfigTest, AStoredConfigWithoutInputResampleMeansBilinear) {
  EXPECT_EQ(TrainConfig{}.input.resample, ResampleFilter::kAreaWhenReducing);
  EXPECT_EQ(ToJson(TrainConfig{}).at("input_resample"), "area");
  nlohmann::json old = ToJson(SmallConfig());
  old.erase("input_resample");
  EXPECT_EQ(ApplyStoredJson(old, "config.json").input.resample, ResampleFilter::kBilinear);
  EXPECT_EQ(ApplyJson(TrainConfig{}, old, "--config").input.resample, ResampleFilter::kAreaWhenReducing);
  old["input_resample"] = "area";
  EXPECT_EQ(ApplyStoredJson(old, "config.json").input.resample, ResampleFilter::kAreaWhenReducing);
  EXPECT_THROW(ApplyJson(TrainConfig{}, {{"input_resample", "cubic"}}, "--flags"), std::invalid_argument);

  // A checkpoint written before the key existed.
  old.erase("input_resample");
  const fs::path file = fs::temp_directory_path() / ("kestrel_old_checkpoint_" + std::to_string(::getpid()) + ".pt");
  torch::serialize::OutputArchive archive;
  archive.write("config", c10::IValue(old.dump()));
  archive.save_to(file.string());
  EXPECT_EQ(ReadCheckpointConfig(file).input.resample, ResampleFilter::kBilinear);
  fs::remove(file);
}

// New runs train in channels-last memory; a configuration stored before the key existed ran in
// NCHW, and resuming it keeps NCHW (the same network, its rounding unchanged).
TEST(TrainConfigTest, AStoredConfigWithoutChannelsLastMeansNchw) {
  EXPECT_TRUE(TrainConfig{}.channels_last);
  EXPECT_EQ(ToJson(TrainConfig{}).at("channels_last"), true);
  EXPECT_TRUE(ModelOptions(TrainConfig{}).channels_last());
  nlohmann::json old = ToJson(SmallConfig());
  old.erase("channels_last");
  EXPECT_FALSE(ApplyStoredJson(old, "config.json").channels_last);
  EXPECT_TRUE(ApplyJson(TrainConfig{}, old, "--config").channels_last);
  old["channels_last"] = true;
  EXPECT_TRUE(ApplyStoredJson(old, "config.json").channels_last);
  EXPECT_THROW(ApplyJson(TrainConfig{}, {{"channels_last", "yes"}}, "--flags"), std::invalid_argument);
}

}  // namespace
}  // namespace kestrel::train
