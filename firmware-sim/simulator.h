// The onboard computer around the runtime (docs/firmware-sim.md): loads a model from a file
// into a static buffer, plans it into a static arena, reads camera frames from a raw frame
// stream and runs them one by one at the camera's rate, with optional fault injection, and
// accounts what a flight computer must know: latency, deadlines, memory, heap allocations,
// stack, validity of every output and the error against the ground truth.
//
// All memory is static (sizes set at build time, firmware-sim/CMakeLists.txt); nothing is
// allocated from reading the model to the last frame (the heap counter checks it).
#ifndef KESTREL_FIRMWARE_SIM_SIMULATOR_H_
#define KESTREL_FIRMWARE_SIM_SIMULATOR_H_

#include <cstddef>
#include <cstdint>
#include <cstdio>

#include "firmware-sim/fault_injector.h"
#include "kestrel/session.h"
#include "kestrel/status.h"

namespace kestrel::fwsim {

// The build-time capacities (CMake cache variables of the same names).
size_t ModelCapacity();  // KESTREL_FW_SIM_MODEL_BYTES
size_t ArenaCapacity();  // KESTREL_FW_SIM_ARENA_BYTES
size_t FrameCapacity();  // KESTREL_FW_SIM_FRAME_BYTES
size_t MaxFrames();      // KESTREL_FW_SIM_MAX_FRAMES: frames whose latency and error are kept

struct SimOptions {
  const char* model_path = nullptr;
  const char* stream_path = nullptr;
  double rate_hz = 0;     // camera rate; 0: the stream's frame_rate_hz
  bool realtime = false;  // sleep to each frame's arrival (false: account deadlines only)
  HeadMode head_mode = HeadMode::kSlidingWindow;
  int32_t window_length = 0;  // 0: the model's sequence_length
  kernels::KernelChoice kernels = kernels::KernelChoice::kAuto;
  int64_t reset_every = 0;  // reset the head before every N-th delivered frame; 0: never
  int64_t gap_reset = 1;    // reset the head when at least this many frames are missing; 0: never
  FaultKind inject = FaultKind::kNone;
  double inject_rate = 0.1;  // per frame
  uint64_t seed = 1;
  int64_t recheck_every = 0;  // re-verify the weights before every N-th delivered frame; 0: never
  size_t arena_limit = 0;     // use at most this much of the static arena; 0: all of it
  int64_t max_frames = 0;     // stop after this many records of the stream; 0: all
  FILE* text = nullptr;       // per-frame pose lines; nullptr: none
  FILE* csv = nullptr;        // per-frame CSV rows; nullptr: none
  // Called with every valid pose (after its CSV row), e.g. the MAVLink sender; nullptr: none.
  void (*on_pose)(void* context, const Pose& pose) = nullptr;
  void* on_pose_context = nullptr;
  bool progress = false;  // progress lines on stderr
};

enum class SimOutcome : uint8_t {
  kCompleted,      // every record was read and handled
  kModelRejected,  // the model failed to load (verification, CRC)
  kSetupFailed,    // the model file, arena or frame buffer did not fit, or the stream did not open
  kStreamError,    // a record of the stream was malformed (the run stopped there)
  kReloadFailed,   // a weight check failed and the model file did not load again
};
const char* SimOutcomeName(SimOutcome outcome);

struct SimReport {
  SimOutcome outcome = SimOutcome::kCompleted;
  Status status;                  // what stopped the run, or what the model load said
  const char* subject = nullptr;  // the file `status` is about (the model's or the stream's path)

  // Model and memory.
  size_t model_bytes = 0;
  uint64_t weight_bytes = 0;
  size_t arena_bytes = 0;              // what the plan needs
  size_t arena_lower_bound_bytes = 0;  // tensors alive at once (as kestrel inspect)
  size_t arena_capacity_bytes = 0;     // static arena (or --arena-limit)
  int32_t window_length = 0;
  HeadMode head_mode = HeadMode::kSlidingWindow;
  const char* kernels = nullptr;  // the kernel table's name (after a successful setup)
  int64_t heap_allocations = 0;   // from reading the model to the last frame
  bool stack_measured = false;
  size_t stack_bytes = 0;  // high-water mark over every runtime call
  size_t stack_bytes_push = 0;

  // Stream and timing.
  uint32_t stream_frames = 0;  // records in the stream
  double stream_rate_hz = 0;
  double rate_hz = 0;
  bool realtime = false;
  int64_t frames = 0;  // frames delivered to the runtime
  int64_t poses = 0;   // valid poses produced
  int64_t frame_errors = 0;
  int64_t invalid_outputs = 0;
  double latency_ms_p50 = 0, latency_ms_p99 = 0, latency_ms_max = 0;
  double response_ms_p99 = 0;
  int64_t deadline_misses = 0, overruns = 0, late_starts = 0;
  double start_delay_ms_max = 0;
  int64_t frames_missing = 0;  // from timestamp gaps between delivered frames
  int64_t resets_gap = 0, resets_periodic = 0;

  // Ground truth.
  int64_t ground_truth_frames = 0;
  double position_error_m_median = 0;
  double orientation_error_deg_median = 0;

  // Faults.
  FaultKind inject = FaultKind::kNone;
  double inject_rate = 0;
  uint64_t seed = 0;
  int64_t faults_injected = 0;
  int64_t weight_checks = 0;
  double weight_check_ms_mean = 0;
  int64_t weight_corruptions_detected = 0;
  int64_t reloads = 0;
  int64_t poses_from_corrupt_weights = 0;  // produced between a flip and its detection
  int64_t detection_delay_frames_max = 0;
};

// Runs the simulation; the report says how far it got. Writes per-frame lines to options.text
// and options.csv, errors and progress to stderr.
SimReport RunSimulation(const SimOptions& options);

// The static buffers, for the bit-flip trials (same capacities, same alignment).
uint8_t* ModelBuffer();
uint8_t* Arena();

// Reads the file into the static model buffer; *size is its length.
Status ReadModelFile(const char* path, size_t* size);

}  // namespace kestrel::fwsim

#endif  // KESTREL_FIRMWARE_SIM_SIMULATOR_H_
