#include "firmware-sim/simulator.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cinttypes>
#include <cmath>
#include <cstdlib>
#include <cstring>

#include "firmware-sim/deadline.h"
#include "firmware-sim/frame_stream_reader.h"
#include "firmware-sim/heap_counter.h"
#include "firmware-sim/pose_check.h"
#include "firmware-sim/stack_meter.h"
#include "kestrel/memory_planner.h"
#include "kestrel/model.h"

namespace kestrel::fwsim {
namespace {

// The simulator's whole memory, fixed at build time like a firmware image's sections. 64-byte
// alignment: the model's weight buffers sit at multiples of 64 from the file's start, so SIMD
// kernels can load them in place.
alignas(64) uint8_t g_model[KESTREL_FW_SIM_MODEL_BYTES];
alignas(64) uint8_t g_arena[KESTREL_FW_SIM_ARENA_BYTES];
alignas(64) uint8_t g_frame[KESTREL_FW_SIM_FRAME_BYTES];
// Per-pose figures for the percentiles and medians.
double g_latency_us[KESTREL_FW_SIM_MAX_FRAMES];
double g_response_us[KESTREL_FW_SIM_MAX_FRAMES];
double g_position_error[KESTREL_FW_SIM_MAX_FRAMES];
double g_orientation_error[KESTREL_FW_SIM_MAX_FRAMES];

constexpr int kLoggedFrameErrors = 20;  // frame errors printed to stderr; the rest only counted

int64_t NowNs() {
  timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return int64_t{t.tv_sec} * 1000000000 + t.tv_nsec;
}

void SleepUntilNs(int64_t deadline_ns) {
  timespec t;
  t.tv_sec = static_cast<time_t>(deadline_ns / 1000000000);
  t.tv_nsec = static_cast<long>(deadline_ns % 1000000000);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &t, nullptr) == EINTR) {
  }
}

// Frames between two timestamps that the camera should have delivered and did not.
int64_t MissingFrames(uint64_t previous_us, uint64_t current_us, double period_us) {
  const int64_t periods = std::llround(static_cast<double>(current_us - previous_us) / period_us);
  return periods > 1 ? periods - 1 : 0;
}

class Simulation {
 public:
  explicit Simulation(const SimOptions& options)
      : options_(options), injector_(options.inject, options.inject_rate, options.seed) {}

  SimReport Run();

 private:
  bool Setup();
  bool LoadModel(bool inject_flip);
  bool CheckWeights(int64_t delivered);
  void RunFrame(FrameRecord& record, int64_t delivered);
  void Summarise();
  void Fail(SimOutcome outcome, const Status& status, const char* subject) {
    report_.outcome = outcome;
    report_.status = status;
    report_.subject = subject;
  }
  void WriteCsvRow(const FrameRecord& record, const char* status, const FrameTiming& timing, const Pose* pose,
                   double position_error, double orientation_error);

  template <typename Call>
  Status Measured(size_t* high_water, Call call) {
    if (!StackMeter::Available()) return call();
    StackMeter::Paint();
    const Status status = call();
    const size_t used = StackMeter::Used();
    if (used > *high_water) *high_water = used;
    return status;
  }

  const SimOptions& options_;
  SimReport report_;
  FaultInjector injector_;
  FrameStreamReader stream_;
  Model model_;
  Session session_;
  SessionOptions session_options_;
  DeadlineAccount* account_ = nullptr;
  size_t stack_other_ = 0;  // high-water of load, plan, init and weight checks

  bool weights_corrupt_ = false;
  int64_t corrupt_since_ = 0;
  double check_us_total_ = 0;
  bool have_pushed_ = false;
  uint64_t last_pushed_us_ = 0;
  int64_t logged_errors_ = 0;
  int64_t wall_origin_ns_ = 0;
  uint64_t first_timestamp_us_ = 0;  // of the stream's first record: arrival 0
  size_t kept_ = 0;                  // entries in the per-pose arrays
  size_t kept_truth_ = 0;
  // For the CSV: the reset before the current frame and the fault injected before it ("": none).
  const char* reset_ = "";
  const char* fault_ = "";
};

Status ReadFileInto(const char* path, uint8_t* buffer, size_t capacity, size_t* size) {
  const int fd = ::open(path, O_RDONLY | O_CLOEXEC);
  if (fd < 0) return Status::Error(StatusCode::kInvalidArgument, "model: cannot open: %s", std::strerror(errno));
  struct stat info;
  if (::fstat(fd, &info) != 0) {
    ::close(fd);
    return Status::Error(StatusCode::kInvalidArgument, "model: cannot stat: %s", std::strerror(errno));
  }
  const uint64_t bytes = static_cast<uint64_t>(info.st_size);
  if (bytes > capacity) {
    ::close(fd);
    return Status::Error(StatusCode::kInvalidArgument,
                         "model: %" PRIu64 " bytes, the static model buffer holds %zu (KESTREL_FW_SIM_MODEL_BYTES)",
                         bytes, capacity);
  }
  size_t done = 0;
  while (done < bytes) {
    const ssize_t got = ::read(fd, buffer + done, static_cast<size_t>(bytes) - done);
    if (got < 0 && errno == EINTR) continue;
    if (got <= 0) {
      const int error = errno;
      ::close(fd);
      return Status::Error(StatusCode::kInvalidArgument, "model: read stopped at byte %zu of %" PRIu64 ": %s", done,
                           bytes, got == 0 ? "end of file" : std::strerror(error));
    }
    done += static_cast<size_t>(got);
  }
  ::close(fd);
  *size = done;
  return Status::Ok();
}

bool Simulation::LoadModel(bool inject_flip) {
  size_t size = 0;
  Status status = ReadFileInto(options_.model_path, g_model, sizeof(g_model), &size);
  if (!status.ok()) {
    Fail(SimOutcome::kSetupFailed, status, options_.model_path);
    return false;
  }
  report_.model_bytes = size;
  if (inject_flip) {
    // A bit flipped in flash before boot: the load must refuse the model. The structure is
    // verified first so that the flip lands in a weight buffer the verifier found.
    Model clean;
    LoadOptions no_crc;
    no_crc.check_weights_crc = false;
    status = clean.Load(g_model, size, no_crc);
    if (status.ok()) {
      const BitLocation bit = injector_.FlipWeightBit(clean, g_model);
      ++report_.faults_injected;
      std::fprintf(stderr, "kestrel-fw-sim: injected a flip of bit %d of model byte %" PRIu64 " before load\n", bit.bit,
                   bit.byte);
    }
  }
  status = Measured(&stack_other_, [&] { return model_.Load(g_model, size); });
  if (!status.ok()) {
    Fail(SimOutcome::kModelRejected, status, options_.model_path);
    if (status.code() == StatusCode::kCorruptWeights) ++report_.weight_corruptions_detected;
    return false;
  }
  report_.weight_bytes = WeightBytes(model_);
  return true;
}

bool Simulation::Setup() {
  Status status = stream_.Open(options_.stream_path);
  if (!status.ok()) {
    Fail(SimOutcome::kSetupFailed, status, options_.stream_path);
    return false;
  }
  report_.stream_frames = stream_.header().frame_count;
  report_.stream_rate_hz = stream_.header().frame_rate_hz;
  report_.rate_hz = options_.rate_hz > 0 ? options_.rate_hz : stream_.header().frame_rate_hz;
  if (stream_.header().pixel_bytes > sizeof(g_frame)) {
    Fail(SimOutcome::kSetupFailed,
         Status::Error(StatusCode::kInvalidArgument,
                       "frames of %" PRIu64 " bytes, the static frame buffer holds %zu (KESTREL_FW_SIM_FRAME_BYTES)",
                       stream_.header().pixel_bytes, sizeof(g_frame)),
         options_.stream_path);
    return false;
  }

  const bool flip_at_load = options_.inject == FaultKind::kBitflipWeights && options_.recheck_every == 0;
  if (!LoadModel(flip_at_load)) return false;

  session_options_.head_mode = options_.head_mode;
  session_options_.window_length = options_.window_length;
  session_options_.kernels = options_.kernels;
  report_.arena_capacity_bytes =
      options_.arena_limit > 0 && options_.arena_limit < sizeof(g_arena) ? options_.arena_limit : sizeof(g_arena);
  // The arena is free until Init: Measure keeps its bookkeeping there.
  MemoryReport need;
  status = Measured(&stack_other_,
                    [&] { return Session::Measure(model_, session_options_, g_arena, sizeof(g_arena), &need); });
  if (status.ok() && need.arena_bytes > report_.arena_capacity_bytes) {
    status = Status::Error(StatusCode::kArenaTooSmall,
                           "arena: the model needs %zu bytes, the static arena holds %zu (KESTREL_FW_SIM_ARENA_BYTES "
                           "or --arena-limit)",
                           need.arena_bytes, report_.arena_capacity_bytes);
  }
  report_.arena_bytes = need.arena_bytes;
  report_.arena_lower_bound_bytes = need.lower_bound_bytes;
  if (status.ok()) {
    status =
        Measured(&stack_other_, [&] { return session_.Init(model_, session_options_, g_arena, need.arena_bytes); });
  }
  if (!status.ok()) {
    Fail(SimOutcome::kSetupFailed, status, options_.model_path);
    return false;
  }
  report_.window_length = session_.window_length();
  report_.kernels = session_.kernel_table().name;
  return true;
}

// Before frame `delivered`: the periodic weight check. On a failed check the model is read
// from its file again (the flash copy) and the session restarts on it: no pose is computed on
// weights that failed a check.
bool Simulation::CheckWeights(int64_t delivered) {
  if (options_.recheck_every <= 0 || delivered % options_.recheck_every != 0) return true;
  const int64_t start = NowNs();
  const Status status = Measured(&stack_other_, [&] { return model_.Reverify(); });
  check_us_total_ += static_cast<double>(NowNs() - start) / 1e3;
  ++report_.weight_checks;
  if (status.ok()) return true;
  ++report_.weight_corruptions_detected;
  if (weights_corrupt_ && delivered - corrupt_since_ > report_.detection_delay_frames_max) {
    report_.detection_delay_frames_max = delivered - corrupt_since_;
  }
  std::fprintf(stderr, "kestrel-fw-sim: frame %" PRId64 ": weight check failed (%s: %s); reloading the model\n",
               delivered, StatusCodeName(status.code()), status.message());
  weights_corrupt_ = false;
  Status reload = Status::Ok();
  if (!LoadModel(false)) {
    reload = report_.status;
  } else {
    reload =
        Measured(&stack_other_, [&] { return session_.Init(model_, session_options_, g_arena, report_.arena_bytes); });
  }
  if (!reload.ok()) {
    Fail(SimOutcome::kReloadFailed, reload, options_.model_path);
    return false;
  }
  ++report_.reloads;
  return true;
}

void Simulation::WriteCsvRow(const FrameRecord& record, const char* status, const FrameTiming& timing, const Pose* pose,
                             double position_error, double orientation_error) {
  const char* reset = reset_;
  const char* fault = fault_;
  FILE* csv = options_.csv;
  if (csv == nullptr) return;
  std::fprintf(csv, "%" PRId64 ",%u,%" PRIu64 ",%s,%.3f,%.3f,%.3f,%.3f,%d,%d,%d,%s,%s,%d", report_.frames, record.index,
               record.timestamp_us, status, timing.arrival_us, timing.start_us, timing.finish_us, timing.compute_us,
               timing.deadline_miss ? 1 : 0, timing.overrun ? 1 : 0, timing.late_start ? 1 : 0, reset, fault,
               weights_corrupt_ ? 1 : 0);
  if (pose != nullptr) {
    std::fprintf(csv, ",%.6f,%.6f,%.6f,%.9f,%.9f,%.9f,%.9f", pose->position[0], pose->position[1], pose->position[2],
                 pose->orientation[0], pose->orientation[1], pose->orientation[2], pose->orientation[3]);
    for (const int32_t raw : pose->raw) std::fprintf(csv, ",%d", raw);
  } else {
    std::fputs(",,,,,,,,,,,,,,", csv);
  }
  if (pose != nullptr && record.has_pose) {
    std::fprintf(csv, ",%.6f,%.6f\n", position_error, orientation_error);
  } else {
    std::fputs(",,\n", csv);
  }
}

void Simulation::RunFrame(FrameRecord& record, int64_t delivered) {
  // The stream's clock scaled to the camera rate: --rate 2x the stream's delivers frames twice
  // as often, gaps included.
  const double arrival_us =
      static_cast<double>(record.timestamp_us - first_timestamp_us_) * report_.stream_rate_hz / report_.rate_hz;
  Pose pose;
  Status status;
  size_t stack = 0;
  int64_t start_ns = 0, finish_ns = 0;
  if (StackMeter::Available()) StackMeter::Paint();
  if (options_.realtime) SleepUntilNs(wall_origin_ns_ + static_cast<int64_t>(arrival_us * 1e3));
  start_ns = NowNs();
  status = session_.Push(record.frame, static_cast<int64_t>(record.timestamp_us), &pose);
  finish_ns = NowNs();
  if (StackMeter::Available()) stack = StackMeter::Used();
  if (stack > report_.stack_bytes_push) report_.stack_bytes_push = stack;

  const double compute_us = static_cast<double>(finish_ns - start_ns) / 1e3;
  const FrameTiming timing = options_.realtime
                                 ? account_->Record(arrival_us, static_cast<double>(start_ns - wall_origin_ns_) / 1e3,
                                                    static_cast<double>(finish_ns - wall_origin_ns_) / 1e3)
                                 : account_->Schedule(arrival_us, compute_us);
  if (!status.ok()) {
    ++report_.frame_errors;
    if (logged_errors_ < kLoggedFrameErrors) {
      std::fprintf(stderr, "kestrel-fw-sim: frame %" PRId64 " (record %u): %s: %s\n", delivered, record.index,
                   StatusCodeName(status.code()), status.message());
    } else if (logged_errors_ == kLoggedFrameErrors) {
      std::fprintf(stderr, "kestrel-fw-sim: further frame errors are only counted\n");
    }
    ++logged_errors_;
    if (options_.text != nullptr) {
      std::fprintf(options_.text, "frame %6" PRId64 "  t %10.6f s  error: %s\n", delivered,
                   static_cast<double>(record.timestamp_us) / 1e6, status.message());
    }
    WriteCsvRow(record, "frame_error", timing, nullptr, 0, 0);
    return;
  }
  have_pushed_ = true;
  last_pushed_us_ = record.timestamp_us;
  if (!IsValidPose(pose)) {
    // Never handed on as a pose.
    ++report_.invalid_outputs;
    std::fprintf(stderr,
                 "kestrel-fw-sim: frame %" PRId64 ": INVALID OUTPUT withheld (position %g %g %g, q %g %g %g %g)\n",
                 delivered, pose.position[0], pose.position[1], pose.position[2], pose.orientation[0],
                 pose.orientation[1], pose.orientation[2], pose.orientation[3]);
    WriteCsvRow(record, "invalid_output", timing, nullptr, 0, 0);
    return;
  }
  ++report_.poses;
  if (weights_corrupt_) ++report_.poses_from_corrupt_weights;
  double position_error = 0, orientation_error = 0;
  if (record.has_pose) {
    position_error = PositionError(pose.position, record.position);
    orientation_error = OrientationErrorDeg(pose.orientation, record.orientation);
    ++report_.ground_truth_frames;
  }
  if (kept_ < MaxFrames()) {
    g_latency_us[kept_] = timing.compute_us;
    g_response_us[kept_] = timing.response_us();
    ++kept_;
    if (record.has_pose) {
      g_position_error[kept_truth_] = position_error;
      g_orientation_error[kept_truth_] = orientation_error;
      ++kept_truth_;
    }
  }
  if (options_.text != nullptr) {
    std::fprintf(options_.text,
                 "frame %6" PRId64
                 "  t %10.6f s  position %11.4f %11.4f %11.4f  orientation %9.6f %9.6f %9.6f %9.6f  "
                 "%8.3f ms%s",
                 delivered, static_cast<double>(record.timestamp_us) / 1e6, pose.position[0], pose.position[1],
                 pose.position[2], pose.orientation[0], pose.orientation[1], pose.orientation[2], pose.orientation[3],
                 timing.compute_us / 1e3, timing.deadline_miss ? "  MISS" : "");
    if (record.has_pose) {
      std::fprintf(options_.text, "  error %.3f m %.2f deg", position_error, orientation_error);
    }
    std::fputc('\n', options_.text);
  }
  WriteCsvRow(record, "ok", timing, &pose, position_error, orientation_error);
  if (options_.on_pose != nullptr) options_.on_pose(options_.on_pose_context, pose);
}

SimReport Simulation::Run() {
  report_.head_mode = options_.head_mode;
  report_.realtime = options_.realtime;
  report_.inject = options_.inject;
  report_.inject_rate = options_.inject_rate;
  report_.seed = options_.seed;
  report_.stack_measured = StackMeter::Available();

  // Everything the run writes to is open before counting starts (stdio buffers are static,
  // main.cc); from here to the last frame nothing may allocate.
  StartCountingAllocations();
  if (!Setup()) {
    StopCountingAllocations();
    report_.heap_allocations = CountedAllocations();
    report_.stack_bytes = stack_other_;
    return report_;
  }
  if (options_.csv != nullptr) {
    std::fputs(
        "frame,record,timestamp_us,status,arrival_us,start_us,finish_us,compute_us,deadline_miss,overrun,"
        "late_start,reset,fault,weights_corrupt,x,y,z,qw,qx,qy,qz,raw_x,raw_y,raw_z,raw_qw,raw_qx,raw_qy,raw_qz,"
        "position_error_m,orientation_error_deg\n",
        options_.csv);
  }
  DeadlineAccount account(1e6 / report_.rate_hz);
  account_ = &account;
  const double stream_period_us = 1e6 / report_.stream_rate_hz;
  const uint32_t records = options_.max_frames > 0 && uint64_t(options_.max_frames) < stream_.header().frame_count
                               ? static_cast<uint32_t>(options_.max_frames)
                               : stream_.header().frame_count;
  bool have_delivered = false;
  uint64_t last_delivered_us = 0;
  int64_t last_progress_ns = NowNs();
  wall_origin_ns_ = NowNs();
  for (uint32_t i = 0; i < records; ++i) {
    FrameRecord record;
    const Status read = stream_.Next(g_frame, sizeof(g_frame), &record);
    if (!read.ok()) {
      Fail(SimOutcome::kStreamError, read, options_.stream_path);
      break;
    }
    if (i == 0) first_timestamp_us_ = record.timestamp_us;
    if (options_.inject == FaultKind::kDropFrame && injector_.Strikes()) {
      ++report_.faults_injected;  // never delivered: no accounting, no output
      continue;
    }
    const int64_t delivered = report_.frames;
    if (have_delivered)
      report_.frames_missing += MissingFrames(last_delivered_us, record.timestamp_us, stream_period_us);
    have_delivered = true;
    last_delivered_us = record.timestamp_us;

    // Between the previous frame and this one: faults in memory, then the frame's own checks.
    fault_ = "";
    reset_ = "";
    if (options_.inject == FaultKind::kStaleState && injector_.Strikes()) {
      injector_.CorruptState(model_, session_);
      ++report_.faults_injected;
      fault_ = "stale-state";
    }
    if (options_.inject == FaultKind::kBitflipWeights && options_.recheck_every > 0 && injector_.Strikes()) {
      injector_.FlipWeightBit(model_, g_model);
      ++report_.faults_injected;
      if (!weights_corrupt_) corrupt_since_ = delivered;
      weights_corrupt_ = true;
      fault_ = "bitflip-weights";
    }
    const int64_t reloads_before = report_.reloads;
    if (!CheckWeights(delivered)) break;
    if (report_.reloads > reloads_before) {
      reset_ = "reload";
    } else if (options_.gap_reset > 0 && have_pushed_ &&
               MissingFrames(last_pushed_us_, record.timestamp_us, stream_period_us) >= options_.gap_reset) {
      session_.Reset();
      ++report_.resets_gap;
      reset_ = "gap";
    } else if (options_.reset_every > 0 && delivered > 0 && delivered % options_.reset_every == 0) {
      session_.Reset();
      ++report_.resets_periodic;
      reset_ = "periodic";
    }
    if (options_.inject == FaultKind::kTruncateFrame && injector_.Strikes()) {
      fault_ = injector_.DamageFrame(&record.frame);
      ++report_.faults_injected;
    }
    RunFrame(record, delivered);
    ++report_.frames;

    if (options_.progress && NowNs() - last_progress_ns > 5000000000) {
      last_progress_ns = NowNs();
      std::fprintf(stderr, "kestrel-fw-sim: %u/%u records, %" PRId64 " poses\n", i + 1, records, report_.poses);
    }
  }
  StopCountingAllocations();
  report_.heap_allocations = CountedAllocations();
  report_.deadline_misses = account.deadline_misses();
  report_.overruns = account.overruns();
  report_.late_starts = account.late_starts();
  report_.start_delay_ms_max = account.max_start_delay_us() / 1e3;
  account_ = nullptr;
  Summarise();
  return report_;
}

void Simulation::Summarise() {
  report_.stack_bytes = stack_other_ > report_.stack_bytes_push ? stack_other_ : report_.stack_bytes_push;
  report_.latency_ms_p50 = Percentile(g_latency_us, kept_, 50) / 1e3;
  report_.latency_ms_p99 = Percentile(g_latency_us, kept_, 99) / 1e3;
  report_.latency_ms_max = Percentile(g_latency_us, kept_, 100) / 1e3;
  report_.response_ms_p99 = Percentile(g_response_us, kept_, 99) / 1e3;
  report_.position_error_m_median = Median(g_position_error, kept_truth_);
  report_.orientation_error_deg_median = Median(g_orientation_error, kept_truth_);
  if (report_.weight_checks > 0) {
    report_.weight_check_ms_mean = check_us_total_ / static_cast<double>(report_.weight_checks) / 1e3;
  }
}

}  // namespace

size_t ModelCapacity() { return sizeof(g_model); }
size_t ArenaCapacity() { return sizeof(g_arena); }
size_t FrameCapacity() { return sizeof(g_frame); }
size_t MaxFrames() { return sizeof(g_latency_us) / sizeof(g_latency_us[0]); }
uint8_t* ModelBuffer() { return g_model; }
uint8_t* Arena() { return g_arena; }

Status ReadModelFile(const char* path, size_t* size) { return ReadFileInto(path, g_model, sizeof(g_model), size); }

const char* SimOutcomeName(SimOutcome outcome) {
  switch (outcome) {
    case SimOutcome::kCompleted:
      return "completed";
    case SimOutcome::kModelRejected:
      return "model_rejected";
    case SimOutcome::kSetupFailed:
      return "setup_failed";
    case SimOutcome::kStreamError:
      return "stream_error";
    case SimOutcome::kReloadFailed:
      return "reload_failed";
  }
  return "unknown";
}

SimReport RunSimulation(const SimOptions& options) {
  Simulation simulation(options);
  return simulation.Run();
}

}  // namespace kestrel::fwsim
