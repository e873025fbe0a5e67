// A frame-by-frame session: camera frame in, pose out, all memory in the caller's arena.
//
//   kestrel::Model model;          // over the model bytes (16-byte aligned)
//   model.Load(bytes, size);
//   kestrel::SessionOptions options;
//   kestrel::MemoryReport need;    // how big the arena must be (host side, or once at start-up)
//   kestrel::Session::Measure(model, options, scratch, scratch_size, &need);
//   kestrel::Session session;
//   session.Init(model, options, arena, need.arena_bytes);
//   session.Push(frame, &pose);    // per frame
//
// Heads with LSTM cells run in one of two modes:
//  - carried state: the cells' state persists from frame to frame until Reset();
//  - sliding window (what training with sequence length L sees): the session keeps the last L
//    int8 feature vectors in a ring in the arena; each frame it zeroes the state and runs the
//    cells over the window, oldest first, then the readout. The CNN runs once per frame only.
//    Until L frames have been pushed since Reset() the window holds the ones there are.
// A fully connected head ignores the mode: the readout runs on the current frame's feature.
#ifndef KESTREL_SESSION_H_
#define KESTREL_SESSION_H_

#include <cstddef>
#include <cstdint>

#include "kestrel/interpreter.h"
#include "kestrel/kernels/kernel_types.h"
#include "kestrel/kernels/select.h"
#include "kestrel/memory_planner.h"
#include "kestrel/model.h"
#include "kestrel/preprocess.h"
#include "kestrel/status.h"
#include "kestrel/worker_pool.h"

namespace kestrel {

enum class HeadMode : uint8_t { kCarriedState, kSlidingWindow };

struct SessionOptions {
  HeadMode head_mode = HeadMode::kSlidingWindow;
  int32_t window_length = 0;  // sliding window: frames; 0 = the model's sequence_length
  // The kernel table (kestrel/kernels/select.h): kAuto is the fastest this CPU runs. Every table
  // gives the same bits; Init fails with kUnsupported for one this build or CPU lacks.
  kernels::KernelChoice kernels = kernels::KernelChoice::kAuto;
  // Threads for the kernels (nullptr: the calling thread only); must outlive the session.
  WorkerPool* workers = nullptr;
};

struct Pose {
  float position[3];           // camera centre in world coordinates, metres
  float orientation[4];        // unit quaternion (w, x, y, z) of the camera-to-world rotation, w >= 0
  int32_t raw[7];              // the output tensor: x, y, z as Q15.16, then w, x, y, z as Q1.30
  int64_t timestamp_us = 0;    // the frame's timestamp as given to Push (0 when none was given)
  uint32_t reset_counter = 0;  // Reset() calls since Init: a jump tells an estimator to re-anchor
  // The model's PoseCovariance (Model::pose_variances): the diagonal of the error covariance the
  // exporter measured on held-out frames; false and zeros when the model does not carry one.
  bool covariance_known = false;
  float position_variance[3] = {0, 0, 0};     // m^2 along the world frame's x, y, z
  float orientation_variance[3] = {0, 0, 0};  // rad^2 about the camera's x, y, z (error rotation)
};

class Session {
 public:
  // The planner options a session with `options` uses on `model`: its window, and the scratch of
  // the kernel table it chooses for as many threads as `options.workers` has. Fails with
  // kUnsupported for a table this build or CPU lacks.
  static Status PlanOptionsFor(const Model& model, const SessionOptions& options, PlanOptions* plan);
  // The arena a session needs, computed in `scratch` (MemoryPlan::BookkeepingBytes(model) bytes).
  static Status Measure(const Model& model, const SessionOptions& options, uint8_t* scratch, size_t scratch_size,
                        MemoryReport* report);

  // Plans `model` into `arena` (16-byte aligned) and resets. Model and arena must outlive the session.
  Status Init(const Model& model, const SessionOptions& options, uint8_t* arena, size_t arena_size);

  // One frame taken at `timestamp_us` (microseconds, any epoch; the pose carries it):
  // preprocessing per the model's InputSpec, then the network.
  Status Push(const Frame& frame, int64_t timestamp_us, Pose* pose);
  // A frame without a timestamp (the pose's timestamp_us is 0): offline tools and tests.
  Status Push(const Frame& frame, Pose* pose) { return Push(frame, 0, pose); }
  // One frame whose int8 input tensor (height * width * channels, NHWC) is already made.
  Status PushInput(const int8_t* input, size_t size, int64_t timestamp_us, Pose* pose);
  Status PushInput(const int8_t* input, size_t size, Pose* pose) { return PushInput(input, size, 0, pose); }
  // Zeroes the LSTM state (real value 0: each state element at its zero point), empties the
  // window and increments the reset counter the poses carry (Init sets it to 0).
  void Reset();
  uint32_t reset_counter() const { return reset_counter_; }

  const MemoryPlan& plan() const { return plan_; }
  const Interpreter& interpreter() const { return interpreter_; }
  // The table SessionOptions::kernels chose (after a successful Init).
  const kernels::KernelTable& kernel_table() const { return *kernels_; }
  void set_observer(const OperatorObserver& observer) { interpreter_.set_observer(observer); }
  HeadMode head_mode() const { return head_mode_; }
  int32_t window_length() const { return plan_.window_length(); }
  int32_t frames_in_window() const { return window_count_; }

 private:
  void ZeroState();
  void ClearHistory();
  void RunNetwork(int64_t timestamp_us, Pose* pose);

  const Model* model_ = nullptr;
  const kernels::KernelTable* kernels_ = nullptr;
  MemoryPlan plan_;
  Interpreter interpreter_;
  InputTransform transform_;
  HeadMode head_mode_ = HeadMode::kSlidingWindow;
  int32_t window_next_ = 0;  // ring slot the next feature goes to
  int32_t window_count_ = 0;
  uint32_t reset_counter_ = 0;
  PoseVariances variances_;
};

}  // namespace kestrel

#endif  // KESTREL_SESSION_H_
