// The memory planner: places every activation and state tensor of a verified model in one arena
// the caller owns, by lifetime, before anything runs.
//
// Steps are the operators in execution order: backbone, then head_recurrent, then head_readout
// (the recurrent ops repeat over a sliding window, but every tensor they write is rewritten
// before it is read on each repetition, so one pass's lifetimes are enough). A tensor lives from
// the step that writes it (the input: step 0) to the last step that reads it (the output: the
// last step). State tensors and the sliding-window feature buffer live for every step.
// Each operator's scratch (what its kernel works in: a slot per thread for its tasks, and the
// LSTM cell's gate rows; kernels::Workspace) is one more block, alive during its step only, so it
// shares memory with tensors that are dead by then, as TFLM's scratch buffers do.
//
// Placement is TFLM's greedy planner: tensors in decreasing size, each at the lowest 16-byte
// aligned offset that overlaps no already placed tensor alive at the same time. A branch that
// feeds only a concat is placed as its channel slice of the concat output (its producer writes
// with pixel_stride = the concat's channels), so the concat copies nothing.
//
// Arena layout: [bookkeeping: one record per tensor][tensor area]. All bookkeeping lives there,
// nothing is allocated; a host tool learns the requirement by Measure with a scratch buffer of
// BookkeepingBytes(model).
#ifndef KESTREL_MEMORY_PLANNER_H_
#define KESTREL_MEMORY_PLANNER_H_

#include <cstddef>
#include <cstdint>

#include "kestrel/kernels/kernel_types.h"
#include "kestrel/model.h"
#include "kestrel/status.h"

namespace kestrel {

struct PlanOptions {
  // Feature vectors kept for a sliding-window head; 0 for none (carried state, FC head).
  int32_t window_length = 0;
  // The scratch the chosen kernel table needs (KernelTable::scratch), and the threads its tasks
  // may run on (WorkerPool::thread_count(), 1 without a pool): one task slot each.
  kernels::KernelScratch scratch;
  int32_t threads = 1;
};

struct MemoryReport {
  size_t arena_bytes = 0;        // what the caller must provide: bookkeeping + tensor area
  size_t bookkeeping_bytes = 0;  // the planner's records
  size_t tensor_bytes = 0;       // the tensor area of this placement
  // The largest total of tensor bytes alive at one step: no placement of these tensors can use a
  // smaller tensor area. tensor_bytes - lower_bound_bytes is the planner's waste.
  size_t lower_bound_bytes = 0;
  // The largest operator scratch (in both figures above at its step; 0 for the reference table).
  size_t largest_scratch_bytes = 0;
  size_t waste_bytes() const { return tensor_bytes - lower_bound_bytes; }
};

class MemoryPlan {
 public:
  static constexpr size_t kAlignment = 16;  // arena pointer and every tensor offset

  // Bytes of bookkeeping for `model` (the scratch Measure needs).
  static size_t BookkeepingBytes(const Model& model);

  // Plans `model` into `arena` (kAlignment-aligned). Needs exactly report().arena_bytes bytes;
  // with fewer it fails with kArenaTooSmall, and report() still says what is needed whenever the
  // bookkeeping itself fitted.
  Status Create(const Model& model, const PlanOptions& options, uint8_t* arena, size_t arena_size);

  // Computes the report using `scratch` (at least BookkeepingBytes(model)) for the bookkeeping only.
  static Status Measure(const Model& model, const PlanOptions& options, uint8_t* scratch, size_t scratch_size,
                        MemoryReport* report);

  bool planned() const { return tensor_area_ != nullptr; }
  const MemoryReport& report() const { return report_; }
  int32_t window_length() const { return window_length_; }

  // Memory of activation or state tensor `index`; nullptr for constants and unused tensors.
  uint8_t* tensor_data(int32_t index) const;
  // Elements from one pixel to the next in an NHWC tensor: its channels, or the concat output's
  // channels for a branch placed as a channel slice.
  int32_t pixel_stride(int32_t index) const { return records_[index].pixel_stride; }
  // The concat output whose slice tensor `index` is, or -1.
  int32_t slice_of(int32_t index) const { return records_[index].slice_of; }
  // Steps during which tensor `index` is alive (first > last: not in the arena).
  int32_t first_step(int32_t index) const { return records_[index].first_step; }
  int32_t last_step(int32_t index) const { return records_[index].last_step; }
  // window_length feature slots of TensorBytes(feature) bytes each.
  uint8_t* window_data() const;
  // The scratch of the operator at `step` (in execution order over the stages), without workers.
  kernels::Workspace workspace(int32_t step) const;

  // One per tensor, one for the feature window, one per operator's scratch; public only so its
  // size is known.
  struct Record {
    uint32_t offset;  // in the tensor area (a plan has at most 2 GiB)
    uint32_t bytes;   // 0: not in the arena
    int32_t first_step;
    int32_t last_step;
    int32_t slice_of;        // concat output this tensor is a channel slice of, or -1
    int32_t channel_offset;  // first channel of that slice
    int32_t pixel_stride;
    int32_t uses;      // operators reading it
    int32_t next;      // next placed record in increasing offset
    int16_t producer;  // operator type writing it (fb::OperatorOptions), NONE if none
    uint8_t placed;
    uint8_t task_slots;  // a scratch record whose block holds a task slot per thread
  };

 private:
  Status Build(const Model& model, const PlanOptions& options, uint8_t* arena, size_t arena_size,
               bool need_tensor_area);

  Record* records_ = nullptr;
  int32_t tensor_count_ = 0;
  int32_t record_count_ = 0;
  size_t task_bytes_ = 0;
  int32_t threads_ = 1;
  uint8_t* tensor_area_ = nullptr;
  int32_t window_length_ = 0;
  MemoryReport report_;
};

}  // namespace kestrel

#endif  // KESTREL_MEMORY_PLANNER_H_
