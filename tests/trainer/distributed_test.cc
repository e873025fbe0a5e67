// Data-parallel training (trainer/train/data_parallel.h): the settings, the sharded loader, and
// groups of two `kestrel train` processes on 127.0.0.1 (run as a user runs them, through
// KESTREL_BIN_DIR): after an epoch the group's parameters equal those of one process trained
// on the same (whole) batches to float tolerance; a group resumes exactly; settings that differ from rank 0's stop
// the group; a killed or stopped rank makes the other one exit with a message in bounded time.
//
// The data: 16 frames of 7scenes-redkitchen seq-01 for training, 8 others for the test split,
// as a pose list. "The combined batch": batch_size (--batch) is the whole group's batch; rank r
// trains on part r of it (batch_loader.h's shards), so one process with the same --batch sees
// exactly the union of the two ranks' parts at every step. Dropout is off where results are
// compared with one process (each rank draws its own masks); rotations are drawn per sample.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>
#include <thread>

#include <torch/torch.h>

#include "tests/support/command.h"
#include "tests/trainer/test_data.h"
#include "trainer/data/batch_loader.h"
#include "trainer/data/dataset.h"
#include "trainer/train/checkpoint.h"
#include "trainer/train/data_parallel.h"
#include "trainer/train/distributed_settings.h"
#include "trainer/train/loss.h"
#include "trainer/train/training_group.h"

extern char** environ;

namespace kestrel::train {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// ---------------------------------------------------------------------------------------------
// Settings from flags and torch's environment variables.

TEST(DistributedSettingsTest, FlagsWinOverTorchsVariables) {
  std::map<std::string, std::string> variables = {
      {"WORLD_SIZE", "4"}, {"RANK", "3"}, {"MASTER_ADDR", "10.1.2.3"}, {"MASTER_PORT", "1234"}};
  auto environment = [&](const char* name) -> const char* {
    const auto it = variables.find(name);
    return it == variables.end() ? nullptr : it->second.c_str();
  };
  DistributedSettings s = ResolveDistributedSettings({}, environment);
  EXPECT_TRUE(s.enabled());
  EXPECT_EQ(s.world_size, 4);
  EXPECT_EQ(s.rank, 3);
  EXPECT_EQ(s.master_addr, "10.1.2.3");
  EXPECT_EQ(s.master_port, 1234);

  DistributedFlags flags;
  flags.rank = 1;
  flags.master = "[::1]:2222";
  flags.timeout_s = 5;
  s = ResolveDistributedSettings(flags, environment);
  EXPECT_EQ(s.world_size, 4);
  EXPECT_EQ(s.rank, 1);
  EXPECT_EQ(s.master_addr, "::1");
  EXPECT_EQ(s.master_port, 2222);
  EXPECT_EQ(s.timeout_s, 5);

  const DistributedSettings single = ResolveDistributedSettings({}, [](const char*) { return nullptr; });
  EXPECT_FALSE(single.enabled());
  EXPECT_EQ(single.rank, 0);
  EXPECT_EQ(single.master_port, 29500);
}

TEST(DistributedSettingsTest, BadValuesNameTheirSource) {
  auto expect_error = [](const DistributedFlags& flags, std::map<std::string, std::string> variables,
                         const std::string& says) {
    auto environment = [&](const char* name) -> const char* {
      const auto it = variables.find(name);
      return it == variables.end() ? nullptr : it->second.c_str();
    };
    try {
      ResolveDistributedSettings(flags, environment);
      ADD_FAILURE() << "accepted; expected an error saying " << says;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
    }
  };
  expect_error({}, {{"WORLD_SIZE", "2"}, {"RANK", "2"}}, "RANK (environment): rank 2 is outside 0..1");
  expect_error({}, {{"WORLD_SIZE", "two"}}, "WORLD_SIZE (environment): 'two' is not an integer");
  expect_error({}, {{"MASTER_PORT", "70000"}}, "MASTER_PORT (environment): port 70000");
  DistributedFlags no_port;
  no_port.master = "trainer-0";
  expect_error(no_port, {}, "--master: 'trainer-0' is not HOST:PORT");
  DistributedFlags rank;
  rank.world_size = 2;
  rank.rank = -1;
  expect_error(rank, {}, "--rank: rank -1 is outside 0..1");
  DistributedFlags backend;
  backend.backend = "mpi";
  expect_error(backend, {}, "--dist-backend: 'mpi'");
}

// ---------------------------------------------------------------------------------------------
// The sharded loader: the parts of all shards are the whole batches.

TEST(ShardedLoaderTest, PartsOfAllShardsAreExactlyTheWholeBatches) {
  const data::Dataset kitchen = data::LoadDataset(testing::SharedData() / "7scenes-redkitchen", data::Split::kTrain);
  std::vector<data::Window> windows = data::MakeSequences(kitchen, 1, 1);
  windows.resize(11);  // 22 samples with the rotated copies: batches of 5, 5, 5, 5, 2
  data::LoaderOptions options;
  options.batch_size = 5;
  options.seed = 3;
  options.workers = 1;
  options.augment_rotation_deg = 20;
  options.input.width = 32;
  options.input.height = 32;
  data::BatchLoader whole_loader(kitchen, windows, options);
  constexpr int kShards = 3;
  std::vector<std::unique_ptr<data::BatchLoader>> part_loaders;
  for (int k = 0; k < kShards; ++k) {
    data::LoaderOptions part_options = options;
    part_options.shards = kShards;
    part_options.shard = k;
    part_loaders.push_back(std::make_unique<data::BatchLoader>(kitchen, windows, part_options));
    EXPECT_EQ(part_loaders.back()->BatchesPerEpoch(), whole_loader.BatchesPerEpoch());
  }
  // Part k of a batch of n holds samples [k n / 3, (k + 1) n / 3).
  const std::vector<std::vector<int>> expected_sizes = {{1, 2, 2}, {1, 2, 2}, {1, 2, 2}, {1, 2, 2}, {0, 1, 1}};
  for (int64_t epoch : {0, 1}) {
    whole_loader.StartEpoch(epoch);
    for (auto& loader : part_loaders) loader->StartEpoch(epoch);
    data::Batch whole;
    for (size_t b = 0; whole_loader.Next(&whole); ++b) {
      ASSERT_LT(b, expected_sizes.size());
      std::vector<data::FrameRef> frames;
      std::vector<int8_t> images;
      std::vector<float> positions, orientations;
      for (int k = 0; k < kShards; ++k) {
        data::Batch part;
        ASSERT_TRUE(part_loaders[k]->Next(&part));
        EXPECT_EQ(part.batch, expected_sizes[b][k]) << "batch " << b << " shard " << k;
        EXPECT_EQ(part.whole_batch, whole.batch);
        frames.insert(frames.end(), part.frames.begin(), part.frames.end());
        images.insert(images.end(), part.images.begin(), part.images.end());
        positions.insert(positions.end(), part.positions.begin(), part.positions.end());
        orientations.insert(orientations.end(), part.orientations.begin(), part.orientations.end());
      }
      ASSERT_EQ(frames.size(), whole.frames.size());
      for (size_t i = 0; i < frames.size(); ++i) {
        EXPECT_EQ(frames[i].frame_index, whole.frames[i].frame_index);
        EXPECT_EQ(frames[i].rotation_deg, whole.frames[i].rotation_deg);
      }
      EXPECT_EQ(images, whole.images) << "epoch " << epoch << " batch " << b;
      EXPECT_EQ(positions, whole.positions);
      EXPECT_EQ(orientations, whole.orientations);
    }
    data::Batch after;
    for (auto& loader : part_loaders) EXPECT_FALSE(loader->Next(&after));
  }
  data::LoaderOptions bad = options;
  bad.shards = 2;
  bad.shard = 2;
  EXPECT_THROW(data::BatchLoader(kitchen, windows, bad), std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------
// The synchronised BatchNorm: N ranks (threads of this process, each with its own group
// member and its own copy of the layer) on their parts of a batch compute what one BatchNorm2d
// computes on the whole batch: outputs, input gradients, parameter gradients summed over the
// ranks, running statistics.

int FreePort();

// Runs body(group, rank) for every rank on a thread of its own, each with a started group member
// on the CPU and a barrier after the body; returns what each rank threw ("" when it did not).
std::vector<std::string> RunRanksInThreads(int world_size, double timeout_s,
                                           const std::function<void(TrainingGroup&, int)>& body) {
  const int port = FreePort();
  std::vector<std::string> failures(static_cast<size_t>(world_size));
  std::vector<std::thread> ranks;
  for (int r = 0; r < world_size; ++r) {
    ranks.emplace_back([&, r] {
      try {
        DistributedSettings settings;
        settings.world_size = world_size;
        settings.rank = r;
        settings.master_port = port;
        settings.timeout_s = timeout_s;
        TrainingGroup group(settings);
        group.Start(torch::kCPU);
        body(group, r);
        group.Barrier();
      } catch (const std::exception& e) {
        failures[size_t(r)] = e.what();
      }
    });
  }
  for (std::thread& t : ranks) t.join();
  return failures;
}

class SynchronisedBatchNormTest : public ::testing::TestWithParam<int> {};

TEST_P(SynchronisedBatchNormTest, RanksOnPartsMatchBatchNorm2dOnTheWholeBatch) {
  const int world_size = GetParam();
  torch::manual_seed(11);
  const model::ConvSpec spec{"conv", 3, 8, 3, 1, 1};
  model::ConvBnRelu whole(spec);
  {
    torch::NoGradGuard no_grad;  // away from BatchNorm's initial state
    whole->bn->weight.uniform_(0.5, 2.0);
    whole->bn->bias.uniform_(-1.0, 1.0);
  }
  // Inputs whose mean is large against their spread; the parts have 2 and 3 samples.
  const torch::Tensor input = torch::randn({5, 3, 9, 7}) * 0.3 + 2.0;
  const torch::Tensor upstream = torch::randn({5, 8, 9, 7});
  const std::vector<int64_t> bounds = world_size == 1 ? std::vector<int64_t>{0, 5} : std::vector<int64_t>{0, 2, 5};

  std::vector<model::ConvBnRelu> parts;
  for (int r = 0; r < world_size; ++r) {
    parts.push_back(model::ConvBnRelu(spec));
    torch::NoGradGuard no_grad;
    for (const auto& p : whole->named_parameters()) parts.back()->named_parameters()[p.key()].copy_(p.value());
  }
  constexpr int kSteps = 3;  // the running statistics follow over several batches
  std::vector<std::vector<torch::Tensor>> outputs(world_size), input_grads(world_size);
  const std::vector<std::string> failures = RunRanksInThreads(world_size, 30, [&](TrainingGroup& group, int r) {
    UseSynchronisedBatchNorm(*parts[r], group);
    for (int step = 0; step < kSteps; ++step) {
      torch::Tensor x = input.slice(0, bounds[r], bounds[r + 1]).clone().requires_grad_(true);
      const torch::Tensor y = parts[r]->forward(x);
      (y * upstream.slice(0, bounds[r], bounds[r + 1])).sum().backward();
      outputs[r].push_back(y.detach());
      input_grads[r].push_back(x.grad().clone());
    }
  });
  for (int r = 0; r < world_size; ++r) ASSERT_EQ(failures[r], "") << "rank " << r;

  for (int step = 0; step < kSteps; ++step) {
    torch::Tensor x = input.clone().requires_grad_(true);
    const torch::Tensor y = whole->forward(x);
    (y * upstream).sum().backward();
    std::vector<torch::Tensor> y_parts, grad_parts;
    for (int r = 0; r < world_size; ++r) {
      y_parts.push_back(outputs[r][step]);
      grad_parts.push_back(input_grads[r][step]);
    }
    const torch::Tensor y_group = torch::cat(y_parts);
    const torch::Tensor grad_group = torch::cat(grad_parts);
    EXPECT_TRUE(torch::allclose(y_group, y, 1e-5, 1e-6))
        << "step " << step << ": |difference| " << (y_group - y).abs().max().item<double>();
    EXPECT_TRUE(torch::allclose(grad_group, x.grad(), 1e-4, 1e-6))
        << "step " << step << ": |difference| " << (grad_group - x.grad()).abs().max().item<double>();
  }
  for (const auto& p : whole->named_parameters()) {
    torch::Tensor sum = torch::zeros_like(p.value());
    for (int r = 0; r < world_size; ++r) sum += parts[r]->named_parameters()[p.key()].grad();
    // Sums of 3 x 315 products per weight: relative to the gradient's size.
    const double difference = (sum - p.value().grad()).norm().item<double>();
    EXPECT_LE(difference, 1e-5 * p.value().grad().norm().item<double>()) << p.key();
  }
  for (const auto& b : whole->named_buffers()) {
    for (int r = 0; r < world_size; ++r) {
      EXPECT_TRUE(torch::allclose(parts[r]->named_buffers()[b.key()], b.value(), 1e-5, 1e-6))
          << b.key() << " on rank " << r;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(WorldSizes, SynchronisedBatchNormTest, ::testing::Values(1, 2),
                         [](const auto& info) { return "ranks" + std::to_string(info.param); });

// The whole network: two ranks on parts of 6 and 7 samples, with the weighted part losses and
// SumGradients, get the gradient of one network on the 13 samples. Tolerance: float rounding is
// amplified in a randomly initialised GoogLeNet; perturbing this network's weights by 1e-7
// (relative) moves its gradients by up to 4e-5 (relative, measured), so 1e-4 is float
// tolerance here, while per-rank BatchNorm statistics instead of the synchronised ones move them
// by 0.4 to 2. (With the LSTM head and the beta loss the same perturbation moves them by 1e-2:
// that configuration cannot be compared this way in float.) NCHW memory: in channels-last the
// whole batch's native BatchNorm rounds differently from the ranks' synchronised one (in double),
// and the gradients of some BatchNorm weights then differ by 1.1-1.2e-4 (docs/distributed.md).
TEST(DataParallelNetworkTest, TwoRanksOnPartsGiveTheWholeBatchsGradient) {
  TrainConfig config;
  config.channels_last = false;
  config.input.width = 64;
  config.input.height = 64;
  config.width_multiplier = 0.25;
  config.fc_features = 64;
  config.dropout = 0;
  torch::manual_seed(5);
  const int64_t n = 13;
  const torch::Tensor frames = torch::randint(-128, 128, {n, 1, 64, 64, 3}).to(torch::kChar);
  const torch::Tensor positions = torch::randn({n, 1, 3});
  const torch::Tensor orientations =
      torch::nn::functional::normalize(torch::randn({n, 1, 4}), torch::nn::functional::NormalizeFuncOptions().dim(2));
  const std::vector<int64_t> bounds = {0, 6, 13};
  auto make = [&] {
    torch::manual_seed(7);
    return model::PoseNet(ModelOptions(config));
  };
  model::PoseNet whole = make();
  PoseLoss whole_loss(LossOptions(config));
  whole->train();
  const torch::Tensor whole_total =
      NetworkLoss(whole_loss, whole->forward(frames), positions, orientations, false, 0).total;
  whole_total.backward();
  const double whole_loss_value = whole_total.item<double>();

  std::vector<model::PoseNet> parts = {make(), make()};
  std::vector<PoseLoss> part_losses = {PoseLoss(LossOptions(config)), PoseLoss(LossOptions(config))};
  const std::vector<std::string> failures = RunRanksInThreads(2, 60, [&](TrainingGroup& group, int r) {
    UseSynchronisedBatchNorm(*parts[r], group);
    parts[r]->train();
    const int64_t b = bounds[r + 1] - bounds[r];
    const torch::Tensor part_loss =
        NetworkLoss(part_losses[r], parts[r]->forward(frames.slice(0, bounds[r], bounds[r + 1])),
                    positions.slice(0, bounds[r], bounds[r + 1]), orientations.slice(0, bounds[r], bounds[r + 1]),
                    false, 0)
            .total *
        (static_cast<double>(b) / n);
    part_loss.backward();
    std::vector<torch::Tensor> parameters = parts[r]->parameters();
    for (const torch::Tensor& p : part_losses[r]->parameters()) parameters.push_back(p);
    const double loss_sum = SumGradients(group, parameters, part_loss.item<double>());
    EXPECT_NEAR(loss_sum, whole_loss_value, 1e-5 * std::abs(whole_loss_value));
  });
  for (int r = 0; r < 2; ++r) ASSERT_EQ(failures[r], "") << "rank " << r;
  for (const auto& p : whole->named_parameters()) {
    for (int r = 0; r < 2; ++r) {
      const torch::Tensor& grad = parts[r]->named_parameters()[p.key()].grad();
      const double difference = (grad - p.value().grad()).norm().item<double>();
      const double size = p.value().grad().norm().item<double>();
      EXPECT_LE(difference, 1e-4 * size) << p.key() << " rank " << r << " relative " << difference / size;
    }
  }
  for (const auto& p : whole_loss->named_parameters()) {
    for (int r = 0; r < 2; ++r) {
      const torch::Tensor& grad = part_losses[r]->named_parameters()[p.key()].grad();
      EXPECT_TRUE(torch::allclose(grad, p.value().grad(), 1e-4, 1e-7)) << "loss." << p.key() << " rank " << r;
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Groups of `kestrel train` processes.

fs::path TestRoot() { return fs::temp_directory_path() / ("kestrel_distributed_test_" + std::to_string(getpid())); }

class RemoveTestRoot : public ::testing::Environment {
 public:
  void TearDown() override { fs::remove_all(TestRoot()); }
};
const ::testing::Environment* const kRemoveTestRoot = ::testing::AddGlobalTestEnvironment(new RemoveTestRoot);

fs::path FreshDir(const std::string& name) {
  const fs::path dir = TestRoot() / name;
  fs::remove_all(dir);
  fs::create_directories(dir.parent_path());
  return dir;
}

// 16 training frames (seq-01 frames 0, 6, ..., 90) and 8 test frames (3, 15, ..., 87) as a pose list.
const fs::path& KitchenFrames() {
  static const fs::path dir = [] {
    const data::Dataset kitchen = data::LoadDataset(testing::SharedData() / "7scenes-redkitchen", data::Split::kTrain);
    const fs::path out = TestRoot() / "kitchen";
    fs::create_directories(out);
    auto write = [&](const char* name, size_t first, size_t step, size_t count) {
      std::ofstream list(out / name);
      list.precision(9);
      for (size_t i = first; i < first + step * count; i += step) {
        const data::FrameRecord& f = kitchen.frames.at(i);
        const Eigen::Quaterniond& q = f.pose.orientation;
        list << fs::absolute(f.image).string() << " " << f.pose.position.x() << " " << f.pose.position.y() << " "
             << f.pose.position.z() << " " << q.w() << " " << q.x() << " " << q.y() << " " << q.z() << "\n";
      }
    };
    write("poses_train.txt", 0, 6, 16);
    write("poses_test.txt", 3, 12, 8);
    return out;
  }();
  return dir;
}

// A small network on one thread per process (two processes share this 2-core machine).
std::vector<std::string> SmallRun(const std::string& learning_rate = "1e-3") {
  return {"--data",        KitchenFrames().string(),
          "--format",      "list",
          "--input-size",  "64",
          "--width",       "0.25",
          "--fc-features", "64",
          "--lr",          learning_rate,
          "--threads",     "1",
          "--workers",     "1",
          "--seed",        "5"};
}

std::vector<std::string> Join(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

int FreePort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  address.sin_port = 0;
  socklen_t length = sizeof(address);
  if (bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)) != 0 ||
      getsockname(fd, reinterpret_cast<sockaddr*>(&address), &length) != 0) {
    close(fd);
    return 0;
  }
  close(fd);
  return ntohs(address.sin_port);
}

// One `kestrel train` process, started without waiting for it (test_support::RunCommand waits,
// and a group needs its ranks running at once, or a rank to kill); stdout and stderr go to `log`.
struct Process {
  pid_t pid = -1;
  fs::path log;
  int status = -1;  // waitpid's, once it exited

  std::string Output() const {
    std::ifstream in(log);
    std::stringstream text;
    text << in.rdbuf();
    return text.str();
  }
};

Process Start(const std::vector<std::string>& train_args, const std::map<std::string, std::string>& variables,
              const fs::path& log) {
  std::vector<std::string> args = {test_support::BinaryPath("kestrel"), "train"};
  args.insert(args.end(), train_args.begin(), train_args.end());
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);

  std::map<std::string, std::string> environment;
  for (char** e = environ; *e != nullptr; ++e) {
    const std::string entry = *e;
    const size_t equals = entry.find('=');
    environment[entry.substr(0, equals)] = entry.substr(equals + 1);
  }
  environment["KESTREL_QUIET"] = "1";
  for (const auto& [name, value] : variables) environment[name] = value;
  std::vector<std::string> entries;
  for (const auto& [name, value] : environment) entries.push_back(name + "=" + value);
  std::vector<char*> envp;
  for (std::string& e : entries) envp.push_back(e.data());
  envp.push_back(nullptr);

  Process process;
  process.log = log;
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  const int error = posix_spawn(&process.pid, argv[0], &actions, nullptr, argv.data(), envp.data());
  posix_spawn_file_actions_destroy(&actions);
  EXPECT_EQ(error, 0) << "cannot start " << argv[0];
  return process;
}

// Waits up to `seconds` for the process to exit; false if it is still running.
bool WaitFor(Process* process, double seconds) {
  const auto deadline = Clock::now() + std::chrono::duration<double>(seconds);
  while (true) {
    const pid_t done = waitpid(process->pid, &process->status, WNOHANG);
    if (done == process->pid) return true;
    if (Clock::now() > deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
}

bool ExitedWith(const Process& p, int code) { return WIFEXITED(p.status) && WEXITSTATUS(p.status) == code; }

void Kill(Process* process) {
  kill(process->pid, SIGKILL);
  waitpid(process->pid, &process->status, 0);
}

constexpr double kRunSeconds = 400;  // a loaded 2-core machine

// Runs rank 0 with flags and rank 1 with torch's environment variables (both ways work), and
// waits for both; rank 1 is given its own --out, which it must leave alone.
void RunGroup(const std::vector<std::string>& args, const fs::path& run, const std::string& name,
              const std::vector<std::string>& rank1_args = {}) {
  const int port = FreePort();
  ASSERT_GT(port, 0);
  Process root =
      Start(Join(args, {"--world-size", "2", "--rank", "0", "--master", "127.0.0.1:" + std::to_string(port)}), {},
            TestRoot() / (name + ".rank0.log"));
  Process other =
      Start(rank1_args.empty() ? args : rank1_args,
            {{"WORLD_SIZE", "2"}, {"RANK", "1"}, {"MASTER_ADDR", "127.0.0.1"}, {"MASTER_PORT", std::to_string(port)}},
            TestRoot() / (name + ".rank1.log"));
  const bool root_done = WaitFor(&root, kRunSeconds);
  const bool other_done = WaitFor(&other, root_done ? 60 : 1);
  if (!root_done) Kill(&root);
  if (!other_done) Kill(&other);
  ASSERT_TRUE(root_done && other_done) << "the group did not finish\n" << root.Output() << other.Output();
  ASSERT_TRUE(ExitedWith(root, 0)) << root.Output();
  ASSERT_TRUE(ExitedWith(other, 0)) << other.Output();
  ASSERT_TRUE(fs::exists(CheckpointPath(run))) << root.Output();
}

void RunSingle(const std::vector<std::string>& args, const std::string& name) {
  Process single = Start(args, {}, TestRoot() / (name + ".log"));
  const bool done = WaitFor(&single, kRunSeconds);
  if (!done) Kill(&single);
  ASSERT_TRUE(done && ExitedWith(single, 0)) << single.Output();
}

// Everything a checkpoint restores of the network and the loss, by name.
std::map<std::string, torch::Tensor> CheckpointTensors(const fs::path& run) {
  const TrainConfig config = ReadCheckpointConfig(CheckpointPath(run));
  model::PoseNet model(ModelOptions(config));
  PoseLoss loss(LossOptions(config));
  const TrainingState state = LoadCheckpoint(CheckpointPath(run), model, &loss, nullptr, torch::kCPU);
  std::map<std::string, torch::Tensor> tensors;
  for (const auto& p : model->named_parameters()) tensors[p.key()] = p.value().clone();
  for (const auto& b : model->named_buffers()) tensors[b.key()] = b.value().clone();
  for (const auto& p : loss->named_parameters()) tensors["loss." + p.key()] = p.value().clone();
  tensors["global_step"] = torch::tensor(state.global_step);
  return tensors;
}

// log.csv as rows of column -> text.
std::vector<std::map<std::string, std::string>> ReadLog(const fs::path& run) {
  std::ifstream in(run / "log.csv");
  auto cells = [](const std::string& line) {
    std::vector<std::string> out;
    std::stringstream stream(line);
    for (std::string cell; std::getline(stream, cell, ',');) out.push_back(cell);
    if (!line.empty() && line.back() == ',') out.emplace_back();
    return out;
  };
  std::string line;
  std::getline(in, line);
  const std::vector<std::string> header = cells(line);
  std::vector<std::map<std::string, std::string>> rows;
  while (std::getline(in, line)) {
    const std::vector<std::string> values = cells(line);
    std::map<std::string, std::string> row;
    for (size_t i = 0; i < header.size() && i < values.size(); ++i) row[header[i]] = values[i];
    rows.push_back(row);
  }
  return rows;
}

struct EqualityCase {
  const char* name;
  std::vector<std::string> flags;
  int64_t steps;
};
void PrintTo(const EqualityCase& c, std::ostream* out) { *out << c.name; }

class GroupEqualsOneProcessTest : public ::testing::TestWithParam<EqualityCase> {};

TEST_P(GroupEqualsOneProcessTest, ParametersAfterKStepsEqualThoseOfOneProcessOnTheWholeBatches) {
  const EqualityCase& c = GetParam();
  // Float rounding is amplified by this training (a random-init GoogLeNet, BatchNorm over a few
  // frames, Adam's sign-like first steps: one process with the learning rate changed by 1e-7
  // relative ends 6 steps 54% of the update away). Comparable in float: dropout off (its masks
  // are per rank), one epoch, and Adam with a large epsilon (a plain gradient step of
  // lr / eps = 1e-5, which does not amplify rounding). docs/distributed.md has the figures.
  // Bilinear input: with the area rule (the default for new runs) the group ended 2.3e-2 of the
  // weights' size away after these 2 steps (train loss 1.3e-3 apart; the untrained test errors
  // equal), against 5.4e-6 with bilinear input. Not yet explained: docs/distributed.md. NCHW
  // memory for the same reason: in channels-last (the default) it ends 4.0e-4 away.
  const std::vector<std::string> args =
      Join(SmallRun("0.01"),
           Join(c.flags, {"--dropout", "0", "--adam-eps", "1000", "--input-resample", "bilinear", "--nchw"}));
  const fs::path single = FreshDir(std::string(c.name) + "_single");
  const fs::path group = FreshDir(std::string(c.name) + "_group");
  const fs::path rank1_out = FreshDir(std::string(c.name) + "_rank1");
  RunSingle(Join(args, {"--out", single.string()}), std::string(c.name) + "_single");
  RunGroup(Join(args, {"--out", group.string()}), group, std::string(c.name) + "_group",
           Join(args, {"--out", rank1_out.string()}));
  EXPECT_FALSE(fs::exists(rank1_out)) << "rank 1 wrote its --out";

  const auto want = CheckpointTensors(single);
  const auto got = CheckpointTensors(group);
  EXPECT_EQ(want.at("global_step").item<int64_t>(), c.steps);
  ASSERT_EQ(want.size(), got.size());
  // Over all parameters and buffers together: the group's distance from the single process
  // against the size of the weights (<= 1e-5) and against how far training moved them from
  // their initial values (<= 1e-2).
  torch::manual_seed(5);
  model::PoseNet untrained(ModelOptions(ReadCheckpointConfig(CheckpointPath(single))));
  std::map<std::string, torch::Tensor> initial;
  for (const auto& p : untrained->named_parameters()) initial[p.key()] = p.value();
  for (const auto& b : untrained->named_buffers()) initial[b.key()] = b.value();
  double difference = 0, size = 0, moved = 0;
  for (const auto& [name, tensor] : want) {
    ASSERT_TRUE(got.count(name)) << name;
    const torch::Tensor& other = got.at(name);
    if (!tensor.is_floating_point()) {
      EXPECT_TRUE(torch::equal(tensor, other)) << name;  // num_batches_tracked, the step
      continue;
    }
    const torch::Tensor a = tensor.to(torch::kDouble);
    difference += (other.to(torch::kDouble) - a).square().sum().item<double>();
    size += a.square().sum().item<double>();
    if (initial.count(name)) moved += (a - initial.at(name).to(torch::kDouble)).square().sum().item<double>();
  }
  difference = std::sqrt(difference);
  size = std::sqrt(size);
  moved = std::sqrt(moved);
  std::printf("[ info ] %s: |group - single| = %.3g |single| = %.3g |single - initial|\n", c.name, difference / size,
              difference / moved);
  EXPECT_LE(difference, 1e-5 * size);
  EXPECT_LE(difference, 1e-2 * moved);
  EXPECT_GT(moved, 1e-4 * size) << "training did not move the weights";

  // The logs agree: the untrained and trained test errors (sharded evaluation), the train loss
  // and errors (gathered from both ranks).
  const auto single_log = ReadLog(single);
  const auto group_log = ReadLog(group);
  ASSERT_EQ(single_log.size(), group_log.size());
  ASSERT_GE(single_log.size(), 2u);
  for (size_t row = 0; row < single_log.size(); ++row) {
    for (const char* column : {"test_median_position_m", "test_median_orientation_deg", "train_loss",
                               "train_median_position_m", "train_median_orientation_deg"}) {
      const std::string& a = single_log[row].at(column);
      const std::string& b = group_log[row].at(column);
      ASSERT_EQ(a.empty(), b.empty()) << column << " row " << row;
      if (a.empty()) continue;
      EXPECT_NEAR(std::stod(b), std::stod(a), 1e-4 * std::abs(std::stod(a))) << column << " row " << row;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Configurations, GroupEqualsOneProcessTest,
                         ::testing::Values(
                             // 16 samples in batches of 10 and 6: parts of 5 and 3.
                             // (Batches of 15 and 1, an empty part on rank 0, are not compared here: BatchNorm
                             // over one 64 x 64 frame is ill-conditioned and the group ends 6e-4 away;
                             // docs/distributed.md.)
                             EqualityCase{"fc_one_epoch", {"--batch", "10", "--epochs", "1"}, 2}),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(GroupResumeTest, ResumedGroupEqualsUninterruptedGroup) {
  // Every random draw: dropout (per rank and step), rotations, shuffling; auxiliary heads.
  const std::vector<std::string> args =
      Join(SmallRun(), {"--head", "fc", "--dropout", "0.5", "--aux-heads", "--augment-rotation", "20", "--batch", "10",
                        "--epochs", "3", "--eval-every", "0"});
  const fs::path straight = FreshDir("resume_straight");
  RunGroup(Join(args, {"--max-steps", "6", "--out", straight.string()}), straight, "resume_straight");

  const fs::path interrupted = FreshDir("resume_interrupted");
  RunGroup(Join(args, {"--max-steps", "3", "--out", interrupted.string()}), interrupted, "resume_first");
  // Rank 1 reads nothing: it is pointed at a folder that does not exist.
  RunGroup({"--resume", interrupted.string(), "--max-steps", "6"}, interrupted, "resume_second",
           {"--resume", (TestRoot() / "nowhere").string(), "--max-steps", "6"});

  const auto want = CheckpointTensors(straight);
  const auto got = CheckpointTensors(interrupted);
  EXPECT_EQ(got.at("global_step").item<int64_t>(), 6);
  ASSERT_EQ(want.size(), got.size());
  for (const auto& [name, tensor] : want) {
    ASSERT_TRUE(got.count(name)) << name;
    EXPECT_TRUE(torch::equal(tensor, got.at(name))) << name << " differs after resuming the group";
  }
}

TEST(GroupSettingsTest, SettingsThatDifferFromRankZerosStopTheGroup) {
  const fs::path run = FreshDir("mismatch");
  const std::vector<std::string> args =
      Join(SmallRun(), {"--max-steps", "2", "--eval-every", "0", "--dist-timeout", "60"});
  const int port = FreePort();
  const std::string master = "127.0.0.1:" + std::to_string(port);
  Process root = Start(Join(args, {"--out", run.string(), "--world-size", "2", "--rank", "0", "--master", master}), {},
                       TestRoot() / "mismatch.rank0.log");
  // Another learning rate; the same thread count (given, equal: allowed).
  Process other = Start(Join(SmallRun("0.5"), {"--max-steps", "2", "--eval-every", "0", "--dist-timeout", "60",
                                               "--world-size", "2", "--rank", "1", "--master", master}),
                        {}, TestRoot() / "mismatch.rank1.log");
  const bool done = WaitFor(&other, kRunSeconds) && WaitFor(&root, 120);
  if (!done) {
    Kill(&root);
    Kill(&other);
  }
  ASSERT_TRUE(done);
  EXPECT_TRUE(ExitedWith(other, 1)) << other.Output();
  EXPECT_NE(other.Output().find("learning_rate: 0.5 here, 0.001 on rank 0"), std::string::npos) << other.Output();
  EXPECT_FALSE(ExitedWith(root, 0)) << root.Output();
}

// Starts a long group run and waits until it has taken a step (rank 0's first checkpoint).
void StartLongGroup(const std::string& name, double timeout_s, Process* root, Process* other) {
  const fs::path run = FreshDir(name);
  const std::vector<std::string> args =
      Join(SmallRun(), {"--max-steps", "100000", "--epochs", "100000", "--checkpoint-every", "1", "--eval-every", "0",
                        "--dist-timeout", std::to_string(timeout_s)});
  const std::string master = "127.0.0.1:" + std::to_string(FreePort());
  *root = Start(Join(args, {"--out", run.string(), "--world-size", "2", "--rank", "0", "--master", master}), {},
                TestRoot() / (name + ".rank0.log"));
  *other = Start(Join(args, {"--world-size", "2", "--rank", "1", "--master", master}), {},
                 TestRoot() / (name + ".rank1.log"));
  const Clock::time_point deadline = Clock::now() + std::chrono::seconds(300);
  while (!fs::exists(CheckpointPath(run)) && Clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_TRUE(fs::exists(CheckpointPath(run))) << root->Output() << other->Output();
}

class KilledRankTest : public ::testing::TestWithParam<int> {};

TEST_P(KilledRankTest, SurvivorExitsWithAMessageLongBeforeTheTimeout) {
  const int victim = GetParam();
  Process processes[2];
  StartLongGroup("killed" + std::to_string(victim), /*timeout_s=*/120, &processes[0], &processes[1]);
  if (HasFatalFailure()) {
    Kill(&processes[0]);
    Kill(&processes[1]);
    return;
  }
  Process& survivor = processes[1 - victim];
  Kill(&processes[victim]);
  const Clock::time_point killed = Clock::now();
  const bool exited = WaitFor(&survivor, 60);
  const double seconds = std::chrono::duration<double>(Clock::now() - killed).count();
  if (!exited) Kill(&survivor);
  ASSERT_TRUE(exited) << "rank " << 1 - victim << " still runs 60 s after rank " << victim << " was killed";
  std::printf("[ info ] rank %d exited %.2f s after rank %d was killed\n", 1 - victim, seconds, victim);
  EXPECT_TRUE(ExitedWith(survivor, 1)) << survivor.Output();
  const std::string output = survivor.Output();
  EXPECT_NE(output.find("kestrel: error: distributed training, rank " + std::to_string(1 - victim) + " of 2"),
            std::string::npos)
      << output;
  EXPECT_NE(output.find("another process of the group died"), std::string::npos) << output;
}

INSTANTIATE_TEST_SUITE_P(Victims, KilledRankTest, ::testing::Values(1, 0),
                         [](const auto& info) { return "rank" + std::to_string(info.param); });

TEST(StoppedRankTest, OtherRankGivesUpAfterTheTimeout) {
  Process root, other;
  StartLongGroup("stopped", /*timeout_s=*/5, &root, &other);
  if (HasFatalFailure()) {
    Kill(&root);
    Kill(&other);
    return;
  }
  kill(other.pid, SIGSTOP);  // alive, connections open, silent
  const Clock::time_point stopped = Clock::now();
  const bool exited = WaitFor(&root, 60);
  const double seconds = std::chrono::duration<double>(Clock::now() - stopped).count();
  Kill(&other);
  if (!exited) Kill(&root);
  ASSERT_TRUE(exited) << "rank 0 still runs 60 s after rank 1 stopped (timeout 5 s)";
  std::printf("[ info ] rank 0 exited %.2f s after rank 1 was stopped (timeout 5 s)\n", seconds);
  EXPECT_GE(seconds, 4.0);
  EXPECT_TRUE(ExitedWith(root, 1)) << root.Output();
  EXPECT_NE(root.Output().find("no answer within 5 s"), std::string::npos) << root.Output();
}

}  // namespace
}  // namespace kestrel::train
