#include "kestrel/memory_planner.h"
#include "kestrel/schema/kestrel_model_generated.h"
#include "ops/operator.h"

#include <cinttypes>
#include <cstdint>

namespace kestrel {
namespace {

using Record = MemoryPlan::Record;

constexpr uint64_t AlignUp(uint64_t bytes) {
  return (bytes + MemoryPlan::kAlignment - 1) / MemoryPlan::kAlignment * MemoryPlan::kAlignment;
}

// Offsets and sizes are stored as uint32; the arithmetic is in uint64 and checked against this.
constexpr uint64_t kMaxArenaBytes = uint64_t{1} << 31;

// What a record stores of `bytes` (larger plans are refused before any offset is stored).
uint32_t StoredBytes(uint64_t bytes) { return static_cast<uint32_t>(bytes > kMaxArenaBytes ? kMaxArenaBytes : bytes); }

constexpr int32_t kNoStep = INT32_MAX;

// Threads a plan gives task slots to at most (far above any core count it is meant for).
constexpr int32_t kMaxThreads = 1024;

// An operator's scratch block: up to 48 bytes of slack that take the 16-byte aligned block to
// the 64-byte boundary its task slots start at, then the slots, then the shared part.
constexpr uint64_t kTaskSlotAlignment = 64;

// A kernel keeps a few values per LSTM gate row (10 bytes in the optimised tables).
constexpr uint64_t kMaxGateRowBytes = 64;

bool AliveTogether(const Record& a, const Record& b) {
  return a.first_step <= b.last_step && b.first_step <= a.last_step;
}

void Touch(Record& record, int32_t step) {
  if (step < record.first_step) record.first_step = step;
  if (step > record.last_step) record.last_step = step;
}

// Calls visit(step, stage, op) for every operator in execution order.
template <typename Visit>
void ForEachOperator(const Model& model, Visit&& visit) {
  int32_t step = 0;
  for (int s = 0; s < kStageCount; ++s) {
    const Stage stage = static_cast<Stage>(s);
    for (int32_t i = 0; i < model.operator_count(stage); ++i) visit(step++, model.op(stage, i));
  }
}

int32_t StepCount(const Model& model) {
  int32_t steps = 0;
  for (int s = 0; s < kStageCount; ++s) steps += model.operator_count(static_cast<Stage>(s));
  return steps;
}

// A record of nothing: not alive at any step, no bytes, no slice, no producer.
Record EmptyRecord() {
  Record r = Record();
  r.first_step = kNoStep;
  r.last_step = -1;
  r.slice_of = -1;
  r.next = -1;
  r.producer = static_cast<int16_t>(fb::OperatorOptions::NONE);
  return r;
}

// Lifetimes, sizes, uses and producers of every tensor; record `tensor_count` is the window.
// Returns the largest size asked for.
uint64_t ComputeLifetimes(const Model& model, int32_t window_length, Record* records) {
  uint64_t largest = 0;
  const int32_t tensors = model.tensor_count();
  const int32_t last = StepCount(model) - 1;
  for (int32_t i = 0; i <= tensors; ++i) {
    records[i] = EmptyRecord();
  }
  ForEachOperator(model, [&](int32_t step, const fb::Operator& op) {
    for (const int32_t input : *op.inputs()) {
      Touch(records[input], step);
      ++records[input].uses;
    }
    const int32_t output = op.outputs()->Get(0);
    Touch(records[output], step);
    records[output].producer = static_cast<int16_t>(op.options_type());
  });
  Touch(records[model.input_tensor()], 0);      // written by preprocessing before step 0
  Touch(records[model.output_tensor()], last);  // read by the session after the last step
  for (int32_t i = 0; i < tensors; ++i) {
    Record& r = records[i];
    const fb::Tensor& t = model.tensor(i);
    if (t.buffer() != 0 || r.last_step < 0) {  // constants stay in the model; unused tensors get nothing
      r.first_step = kNoStep;
      r.last_step = -1;
      continue;
    }
    if (t.is_state()) {
      r.first_step = 0;
      r.last_step = last;
    }
    const uint64_t bytes = TensorBytes(t);
    if (bytes > largest) largest = bytes;
    r.bytes = StoredBytes(bytes);
    r.pixel_stride = t.shape()->Get(t.shape()->size() - 1);
  }
  Record& window = records[tensors];
  if (window_length > 0) {
    const uint64_t bytes = uint64_t(window_length) * TensorBytes(model.tensor(model.feature_tensor()));
    if (bytes > largest) largest = bytes;
    window.bytes = StoredBytes(bytes);
    window.first_step = 0;
    window.last_step = last;
  }
  return largest;
}

// One scratch record per step, alive at that step only, sized by the operator's request.
// Returns the largest.
uint64_t ComputeScratch(const Model& model, const PlanOptions& options, Record* records) {
  uint64_t largest = 0;
  ForEachOperator(model, [&](int32_t step, const fb::Operator& op) {
    Record& r = records[step];
    r = EmptyRecord();
    const ops::ScratchRequest request = ops::OperatorDefOf(op.options_type())->scratch(model, op, options.scratch);
    uint64_t bytes = 0;
    if (request.task_slots && options.scratch.task_bytes > 0) {
      r.task_slots = 1;
      bytes = kTaskSlotAlignment - MemoryPlan::kAlignment + uint64_t(options.threads) * options.scratch.task_bytes;
    }
    bytes += AlignUp(request.shared_bytes);
    if (bytes > largest) largest = bytes;
    r.bytes = StoredBytes(bytes);
    r.first_step = bytes > 0 ? step : kNoStep;
    r.last_step = bytes > 0 ? step : -1;
  });
  return largest;
}

// An output read only by one concat, of an operator that may write a channel slice
// (OperatorDef::output_may_be_concat_slice), becomes that concat's channel slice; the concat
// output then lives from the first slice's producer on.
void PlaceConcatSlices(const Model& model, Record* records) {
  const int32_t special[] = {model.input_tensor(), model.feature_tensor(), model.output_tensor()};
  ForEachOperator(model, [&](int32_t, const fb::Operator& op) {
    if (ops::OperatorDefOf(op.options_type()) != &ops::kConcat) return;
    const int32_t output = op.outputs()->Get(0);
    int32_t channel = 0;
    for (const int32_t input : *op.inputs()) {
      Record& r = records[input];
      const ops::OperatorDef* producer = ops::OperatorDefOf(static_cast<fb::OperatorOptions>(r.producer));
      bool eligible = r.uses == 1 && r.bytes > 0 && producer != nullptr && producer->output_may_be_concat_slice;
      for (const int32_t s : special) eligible = eligible && input != s;
      if (eligible) {
        r.slice_of = output;
        r.channel_offset = channel;
        r.pixel_stride = records[output].pixel_stride;
        Touch(records[output], r.first_step);
      }
      channel += model.tensor(input).shape()->Get(3);
    }
  });
}

// Greedy by size: each record at the lowest offset clear of every placed record alive at the
// same time. Placed records form a list in increasing offset. Returns the tensor area's size,
// or a size above kMaxArenaBytes as soon as one record would end there (nothing more is placed).
uint64_t PlaceGreedily(Record* records, int32_t count) {
  int32_t head = -1;
  uint64_t area = 0;
  for (;;) {
    int32_t pick = -1;  // largest unplaced; ties: earlier first use, then lower index
    for (int32_t i = 0; i < count; ++i) {
      const Record& r = records[i];
      if (r.bytes == 0 || r.slice_of >= 0 || r.placed) continue;
      if (pick < 0 || r.bytes > records[pick].bytes ||
          (r.bytes == records[pick].bytes && r.first_step < records[pick].first_step)) {
        pick = i;
      }
    }
    if (pick < 0) return area;
    Record& placing = records[pick];
    const uint64_t size = AlignUp(placing.bytes);
    uint64_t offset = 0;
    for (int32_t p = head; p >= 0; p = records[p].next) {
      const Record& placed = records[p];
      if (!AliveTogether(placed, placing)) continue;
      if (offset + size <= placed.offset) break;
      const uint64_t end = placed.offset + AlignUp(placed.bytes);
      if (end > offset) offset = end;
    }
    if (offset + size > kMaxArenaBytes) return offset + size;
    placing.offset = static_cast<uint32_t>(offset);
    placing.placed = 1;
    if (offset + size > area) area = offset + size;
    if (head < 0 || records[head].offset > offset) {
      placing.next = head;
      head = pick;
    } else {
      int32_t p = head;
      while (records[p].next >= 0 && records[records[p].next].offset <= offset) p = records[p].next;
      placing.next = records[p].next;
      records[p].next = pick;
    }
  }
}

}  // namespace

size_t MemoryPlan::BookkeepingBytes(const Model& model) {
  return static_cast<size_t>(AlignUp(uint64_t(model.tensor_count() + 1 + StepCount(model)) * sizeof(Record)));
}

Status MemoryPlan::Create(const Model& model, const PlanOptions& options, uint8_t* arena, size_t arena_size) {
  return Build(model, options, arena, arena_size, true);
}

Status MemoryPlan::Measure(const Model& model, const PlanOptions& options, uint8_t* scratch, size_t scratch_size,
                           MemoryReport* report) {
  MemoryPlan plan;
  const Status status = plan.Build(model, options, scratch, scratch_size, false);
  if (report != nullptr) *report = plan.report_;
  return status;
}

Status MemoryPlan::Build(const Model& model, const PlanOptions& options, uint8_t* arena, size_t arena_size,
                         bool need_tensor_area) {
  records_ = nullptr;
  tensor_area_ = nullptr;
  report_ = MemoryReport();
  if (!model.loaded()) return Status::Error(StatusCode::kInvalidArgument, "memory plan: the model is not loaded");
  if (options.window_length < 0 || options.window_length > Model::kMaxSequenceLength) {
    return Status::Error(StatusCode::kInvalidArgument, "memory plan: window_length %" PRId32 " outside 0..%" PRId32,
                         options.window_length, Model::kMaxSequenceLength);
  }
  if (options.threads < 1 || options.threads > kMaxThreads) {
    return Status::Error(StatusCode::kInvalidArgument, "memory plan: threads %" PRId32 " outside 1..%" PRId32,
                         options.threads, kMaxThreads);
  }
  if (options.scratch.task_bytes % kTaskSlotAlignment != 0 || options.scratch.task_bytes > kMaxArenaBytes) {
    return Status::Error(StatusCode::kInvalidArgument,
                         "memory plan: the kernel table's task_bytes %zu is not a multiple of %llu below 2 GiB",
                         options.scratch.task_bytes, static_cast<unsigned long long>(kTaskSlotAlignment));
  }
  if (options.scratch.lstm_gate_row_bytes > kMaxGateRowBytes) {
    return Status::Error(StatusCode::kInvalidArgument,
                         "memory plan: the kernel table's lstm_gate_row_bytes %zu is more than %llu",
                         options.scratch.lstm_gate_row_bytes, static_cast<unsigned long long>(kMaxGateRowBytes));
  }
  if (arena == nullptr || reinterpret_cast<uintptr_t>(arena) % kAlignment != 0) {
    return Status::Error(StatusCode::kInvalidArgument, "memory plan: arena %p is null or not %zu-byte aligned",
                         static_cast<void*>(arena), kAlignment);
  }
  const size_t bookkeeping = BookkeepingBytes(model);
  if (arena_size < bookkeeping) {
    return Status::Error(StatusCode::kArenaTooSmall,
                         "arena of %zu bytes cannot hold the planner's bookkeeping (%zu bytes for %" PRId32
                         " tensors); "
                         "the whole plan needs more (MemoryPlan::Measure tells how much)",
                         arena_size, bookkeeping, model.tensor_count());
  }
  Record* records = reinterpret_cast<Record*>(arena);
  const int32_t steps = StepCount(model);
  const int32_t count = model.tensor_count() + 1 + steps;
  const uint64_t largest_tensor = ComputeLifetimes(model, options.window_length, records);
  const uint64_t largest_scratch = ComputeScratch(model, options, records + model.tensor_count() + 1);
  if (largest_tensor > kMaxArenaBytes || largest_scratch > kMaxArenaBytes) {
    return Status::Error(
        StatusCode::kUnsupported, "memory plan: a tensor or scratch block of %llu bytes, more than 2 GiB",
        static_cast<unsigned long long>(largest_tensor > largest_scratch ? largest_tensor : largest_scratch));
  }
  PlaceConcatSlices(model, records);
  const uint64_t area = PlaceGreedily(records, count);
  if (area + bookkeeping > kMaxArenaBytes) {
    return Status::Error(StatusCode::kUnsupported, "memory plan: more than 2 GiB of tensors (%llu bytes placed so far)",
                         static_cast<unsigned long long>(area));
  }

  // Slices take their concat's memory.
  for (int32_t i = 0; i < count; ++i) {
    Record& r = records[i];
    if (r.slice_of >= 0) r.offset = records[r.slice_of].offset + static_cast<uint32_t>(r.channel_offset);
  }
  uint64_t lower_bound = 0;
  for (int32_t step = 0; step < steps; ++step) {
    uint64_t alive = 0;
    for (int32_t i = 0; i < count; ++i) {
      const Record& r = records[i];
      if (r.bytes > 0 && r.slice_of < 0 && r.first_step <= step && step <= r.last_step) alive += r.bytes;
    }
    if (alive > lower_bound) lower_bound = alive;
  }
  report_.bookkeeping_bytes = bookkeeping;
  report_.tensor_bytes = static_cast<size_t>(area);
  report_.arena_bytes = bookkeeping + static_cast<size_t>(area);
  report_.lower_bound_bytes = static_cast<size_t>(lower_bound);
  report_.largest_scratch_bytes = static_cast<size_t>(largest_scratch);
  if (need_tensor_area && arena_size < report_.arena_bytes) {
    return Status::Error(StatusCode::kArenaTooSmall,
                         "arena of %zu bytes is too small: the plan needs %zu (%zu bookkeeping + %zu tensors)",
                         arena_size, report_.arena_bytes, bookkeeping, report_.tensor_bytes);
  }
  records_ = records;
  tensor_count_ = model.tensor_count();
  record_count_ = count;
  task_bytes_ = options.scratch.task_bytes;
  threads_ = options.threads;
  window_length_ = options.window_length;
  if (need_tensor_area) tensor_area_ = arena + bookkeeping;
  return Status::Ok();
}

uint8_t* MemoryPlan::tensor_data(int32_t index) const {
  const Record& r = records_[index];
  if (r.bytes == 0 || tensor_area_ == nullptr) return nullptr;
  return tensor_area_ + r.offset;
}

uint8_t* MemoryPlan::window_data() const { return tensor_data(tensor_count_); }

kernels::Workspace MemoryPlan::workspace(int32_t step) const {
  kernels::Workspace workspace;
  const Record& r = records_[tensor_count_ + 1 + step];
  if (r.bytes == 0 || tensor_area_ == nullptr) return workspace;
  uint8_t* const block = tensor_area_ + r.offset;
  workspace.shared = block;
  if (r.task_slots != 0) {
    const uintptr_t misalignment = reinterpret_cast<uintptr_t>(block) % kTaskSlotAlignment;
    workspace.tasks = block + (misalignment == 0 ? 0 : kTaskSlotAlignment - misalignment);
    workspace.task_bytes = task_bytes_;
    workspace.shared = workspace.tasks + static_cast<size_t>(threads_) * task_bytes_;
  }
  return workspace;
}

}  // namespace kestrel
