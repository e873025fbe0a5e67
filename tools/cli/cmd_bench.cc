// kestrel bench --model MODEL [--threads N] [--frames 50] [--warmup 5] [--kernels auto|reference|...]
//               [--images DIR] [--mode window|carried] [--window L] [--json]
//
// Times the runtime frame by frame: camera frames (real 7-Scenes frames when the shared data is
// there, trainer/data/camera_frames.h) pushed through Session::Push, so preprocessing is included and shown as
// its own row. Prints the median and p99 ms per frame over the timed frames after the warm-up,
// multiply-adds per second, and a per-operator table (mean ms per frame, through the
// interpreter's before/after operator hooks). Speed is reported, never asserted.
#include <cinttypes>
#include <cstdio>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "kestrel/model_stats.h"
#include "kestrel/schema/kestrel_model_generated.h"
#include "tools/cli/commands.h"
#include "tools/cli/session_flags.h"
#include "tools/host/host_session.h"
#include "tools/host/timing.h"
#include "trainer/data/bgr_frame.h"
#include "trainer/data/camera_frames.h"
#include "trainer/model_file/model_file.h"
#include "trainer/util/progress.h"

namespace kestrel::tools {
namespace {

struct BenchFlags {
  std::string model;
  int frames = 50;
  int warmup = 5;
  std::string images;
  bool json = false;
  SessionFlags session;
  KernelFlags kernels;
};

// Accumulates the time of every operator (all stages, in execution order) across frames, and the
// time from the start of a push to its first operator (preprocessing).
class OperatorClock {
 public:
  explicit OperatorClock(const Model& model) {
    for (int s = 0; s < kStageCount; ++s) {
      offset_[s] = static_cast<int32_t>(total_ms_.size());
      total_ms_.resize(total_ms_.size() + size_t(model.operator_count(static_cast<Stage>(s))), 0.0);
    }
  }

  OperatorObserver Observer() {
    OperatorObserver observer;
    observer.context = this;
    observer.before_operator = [](void* context, Stage, int32_t) {
      auto* self = static_cast<OperatorClock*>(context);
      self->op_start_ = host::NowMs();
      if (self->first_op_ms_ < 0) self->first_op_ms_ = self->op_start_;
    };
    observer.after_operator = [](void* context, Stage stage, int32_t index, int32_t, const void*, int32_t) {
      auto* self = static_cast<OperatorClock*>(context);
      self->total_ms_[size_t(self->offset_[int(stage)] + index)] += host::NowMs() - self->op_start_;
    };
    return observer;
  }

  void StartFrame(double now_ms) {
    frame_start_ms_ = now_ms;
    first_op_ms_ = -1;
  }
  double preprocess_ms() const { return first_op_ms_ - frame_start_ms_; }
  void Reset() { std::fill(total_ms_.begin(), total_ms_.end(), 0.0); }
  double total_ms(Stage stage, int32_t index) const { return total_ms_[size_t(offset_[int(stage)] + index)]; }

 private:
  std::vector<double> total_ms_;
  int32_t offset_[kStageCount] = {};
  double op_start_ = 0;
  double frame_start_ms_ = 0;
  double first_op_ms_ = -1;
};

std::string ShapeText(const fb::Tensor& t) {
  std::string text;
  for (uint32_t i = 0; i < t.shape()->size(); ++i) text += (i ? "x" : "") + std::to_string(t.shape()->Get(i));
  return text;
}

std::string LoadAverage() {
  std::ifstream in("/proc/loadavg");
  std::string one, five, fifteen;
  in >> one >> five >> fifteen;
  return in ? one + " " + five + " " + fifteen : "unknown";
}

int Bench(const BenchFlags& flags) {
  SessionOptions options = flags.session.ToOptions();
  const std::unique_ptr<host::ThreadPool> workers = flags.kernels.Apply(&options);
  host::HostSession host_session(model_file::ReadFileAligned(flags.model), options, flags.model);
  const Model& model = host_session.model();
  Session& session = host_session.session();
  const kernels::KernelTable& kernels = session.kernel_table();
  const data::CameraFrames frames = data::LoadCameraFrames(flags.images, std::min(flags.frames, 150));
  const std::string load_before = LoadAverage();

  OperatorClock clock(model);
  session.set_observer(clock.Observer());
  util::Progress progress("bench", flags.warmup + flags.frames, "frames");
  const bool show = util::Progress::Enabled();
  std::vector<double> frame_ms, preprocess_ms;
  Pose pose;
  for (int f = 0; f < flags.warmup + flags.frames; ++f) {
    if (f == flags.warmup) clock.Reset();
    const Frame frame = data::BgrFrame(frames.images[size_t(f) % frames.images.size()]);
    const double start = host::NowMs();
    clock.StartFrame(start);
    host::CheckStatus(session.Push(frame, &pose), "push");
    const double ms = host::NowMs() - start;
    if (f >= flags.warmup) {
      frame_ms.push_back(ms);
      preprocess_ms.push_back(clock.preprocess_ms());
    }
    if (show) {
      char last[32];
      std::snprintf(last, sizeof last, "%.2f ms", ms);
      progress.Update(f + 1, last);
    }
  }
  if (show) progress.Finish();
  const host::TimingSummary summary = host::Summarize(frame_ms);
  const host::TimingSummary preprocess = host::Summarize(preprocess_ms);

  const ModelStats stats = ComputeModelStats(model);
  const int32_t window = session.window_length();
  const int32_t recurrent_runs = model.has_recurrent_head() && session.head_mode() == HeadMode::kSlidingWindow
                                     ? window
                                     : (model.has_recurrent_head() ? 1 : 0);
  const int64_t macs = stats.macs + std::max(recurrent_runs - 1, 0) * stats.recurrent_macs;
  const double frames_timed = double(flags.frames);

  nlohmann::json ops = nlohmann::json::array();
  for (int s = 0; s < kStageCount; ++s) {
    const Stage stage = static_cast<Stage>(s);
    const int64_t runs = stage == Stage::kRecurrent ? recurrent_runs : 1;
    for (int32_t i = 0; i < model.operator_count(stage); ++i) {
      const fb::Operator& op = model.op(stage, i);
      const double ms = clock.total_ms(stage, i) / frames_timed;
      const int64_t op_macs = ComputeOperatorStats(model, op).macs * runs;
      ops.push_back({{"stage", StageName(stage)},
                     {"index", i},
                     {"name", op.name() ? op.name()->str() : ""},
                     {"type", OperatorTypeName(op.options_type())},
                     {"shape", ShapeText(model.tensor(op.outputs()->Get(0)))},
                     {"macs", op_macs},
                     {"ms", ms},
                     {"share", ms / summary.mean_ms},
                     {"gmacs_per_s", ms > 0 ? double(op_macs) / (ms * 1e6) : 0.0}});
    }
  }
  const double gmacs = double(macs) / (summary.median_ms * 1e6);
  const std::string load_after = LoadAverage();

  if (flags.json) {
    const nlohmann::json out = {{"model", flags.model},
                                {"kernels", kernels.name},
                                {"threads", flags.kernels.threads},
                                {"frames", flags.frames},
                                {"warmup", flags.warmup},
                                {"input", frames.description},
                                {"timed", "Session::Push on camera frames (preprocessing included)"},
                                {"head_mode", HeadModeName(session.head_mode())},
                                {"window_length", window},
                                {"macs", macs},
                                {"median_ms", summary.median_ms},
                                {"p99_ms", summary.p99_ms},
                                {"mean_ms", summary.mean_ms},
                                {"min_ms", summary.min_ms},
                                {"max_ms", summary.max_ms},
                                {"gmacs_per_s", gmacs},
                                {"preprocess_ms", preprocess.mean_ms},
                                {"arena_bytes", host_session.arena_bytes()},
                                {"load_average_before", load_before},
                                {"load_average_after", load_after},
                                {"ops", ops}};
    std::printf("%s\n", out.dump(2).c_str());
    return 0;
  }
  std::printf("kestrel bench %s\n", flags.model.c_str());
  std::printf("kernels %s, threads %d", kernels.name, flags.kernels.threads);
  std::printf("; head mode %s, window %d\n", HeadModeName(session.head_mode()), window);
  std::printf("input: %s; %d warm-up + %d timed frames through Session::Push (preprocessing included)\n",
              frames.description.c_str(), flags.warmup, flags.frames);
  std::printf("load average before %s, after %s\n\n", load_before.c_str(), load_after.c_str());
  std::printf("%-15s %4s  %-30s %-15s %-14s %12s %9s %7s %8s\n", "stage", "#", "name", "type", "output", "macs", "ms",
              "share", "GMAC/s");
  std::printf("%-15s %4s  %-30s %-15s %-14s %12s %9.3f %6.1f%% %8s\n", "-", "", "preprocess", "Preprocess", "", "",
              preprocess.mean_ms, 100.0 * preprocess.mean_ms / summary.mean_ms, "");
  for (const auto& op : ops) {
    std::printf("%-15s %4d  %-30s %-15s %-14s %12" PRId64 " %9.3f %6.1f%% %8.2f\n",
                op["stage"].get<std::string>().c_str(), op["index"].get<int>(), op["name"].get<std::string>().c_str(),
                op["type"].get<std::string>().c_str(), op["shape"].get<std::string>().c_str(),
                op["macs"].get<int64_t>(), op["ms"].get<double>(), 100.0 * op["share"].get<double>(),
                op["gmacs_per_s"].get<double>());
  }
  std::printf("(per operator: mean ms per frame over the timed frames; share of the mean frame time)\n\n");
  std::printf("per frame      median %.3f ms, p99 %.3f ms (mean %.3f, min %.3f, max %.3f) over %d frames\n",
              summary.median_ms, summary.p99_ms, summary.mean_ms, summary.min_ms, summary.max_ms, flags.frames);
  std::printf("multiply-adds  %.4f G per frame: %.2f G MAC/s at the median\n", double(macs) * 1e-9, gmacs);
  return 0;
}

}  // namespace

void AddBenchCommand(CLI::App& app) {
  auto flags = std::make_shared<BenchFlags>();
  CLI::App* command = app.add_subcommand("bench", "Time the runtime per frame and per operator");
  command->add_option("--model", flags->model, "model file (.kestrel)")->required();
  command->add_option("--frames", flags->frames, "timed frames (>= 50 for a p99)")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  command->add_option("--warmup", flags->warmup, "untimed frames first")
      ->check(CLI::Range(0, 100000))
      ->capture_default_str();
  flags->kernels.AddTo(command);
  command->add_option("--images", flags->images, "folder of .jpg/.png frames (default: the shared 7-Scenes frames)");
  command->add_flag("--json", flags->json, "print JSON");
  flags->session.AddTo(command);
  command->callback([flags] { ExitCode() = Bench(*flags); });
}

}  // namespace kestrel::tools
