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

// Tensor offsets are stored as uint64 but must address the caller's memory.
constexpr uint64_t kMaxArenaBytes = uint64_t{1} << 31;

constexpr int32_t kNoStep = INT32_MAX;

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

// Lifetimes, sizes, uses and producers of every tensor; record `tensor_count` is the window.
void ComputeLifetimes(const Model& model, int32_t window_length, Record* records) {
  const int32_t tensors = model.tensor_count();
  const int32_t last = StepCount(model) - 1;
  for (int32_t i = 0; i <= tensors; ++i) {
    Record& r = records[i];
    r = Record();
    r.first_step = kNoStep;
    r.last_step = -1;
    r.slice_of = -1;
    r.next = -1;
    r.producer = static_cast<int32_t>(fb::OperatorOptions::NONE);
  }
  ForEachOperator(model, [&](int32_t step, const fb::Operator& op) {
    for (const int32_t input : *op.inputs()) {
      Touch(records[input], step);
      ++records[input].uses;
    }
    const int32_t output = op.outputs()->Get(0);
    Touch(records[output], step);
    records[output].producer = static_cast<int32_t>(op.options_type());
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
    r.bytes = TensorBytes(t);
    r.pixel_stride = t.shape()->Get(t.shape()->size() - 1);
  }
  Record& window = records[tensors];
  if (window_length > 0) {
    window.bytes = uint64_t(window_length) * TensorBytes(model.tensor(model.feature_tensor()));
    window.first_step = 0;
    window.last_step = last;
  }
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
// same time. Placed records form a list in increasing offset. Returns the tensor area's size.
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
    placing.offset = offset;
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
  return static_cast<size_t>(AlignUp(uint64_t(model.tensor_count() + 1) * sizeof(Record)));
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
  const int32_t count = model.tensor_count() + 1;
  ComputeLifetimes(model, options.window_length, records);
  PlaceConcatSlices(model, records);
  const uint64_t area = PlaceGreedily(records, count);

  // Slices take their concat's memory.
  for (int32_t i = 0; i < count; ++i) {
    Record& r = records[i];
    if (r.slice_of >= 0) r.offset = records[r.slice_of].offset + uint64_t(r.channel_offset);
  }
  uint64_t lower_bound = 0;
  const int32_t steps = StepCount(model);
  for (int32_t step = 0; step < steps; ++step) {
    uint64_t alive = 0;
    for (int32_t i = 0; i < count; ++i) {
      const Record& r = records[i];
      if (r.bytes > 0 && r.slice_of < 0 && r.first_step <= step && step <= r.last_step) alive += r.bytes;
    }
    if (alive > lower_bound) lower_bound = alive;
  }
  if (area + bookkeeping > kMaxArenaBytes) {
    return Status::Error(StatusCode::kUnsupported, "memory plan: %llu bytes of tensors, more than 2 GiB",
                         static_cast<unsigned long long>(area));
  }
  report_.bookkeeping_bytes = bookkeeping;
  report_.tensor_bytes = static_cast<size_t>(area);
  report_.arena_bytes = bookkeeping + static_cast<size_t>(area);
  report_.lower_bound_bytes = static_cast<size_t>(lower_bound);
  if (need_tensor_area && arena_size < report_.arena_bytes) {
    return Status::Error(StatusCode::kArenaTooSmall,
                         "arena of %zu bytes is too small: the plan needs %zu (%zu bookkeeping + %zu tensors)",
                         arena_size, report_.arena_bytes, bookkeeping, report_.tensor_bytes);
  }
  records_ = records;
  record_count_ = count;
  window_length_ = options.window_length;
  if (need_tensor_area) tensor_area_ = arena + bookkeeping;
  return Status::Ok();
}

uint8_t* MemoryPlan::tensor_data(int32_t index) const {
  const Record& r = records_[index];
  if (r.bytes == 0 || tensor_area_ == nullptr) return nullptr;
  return tensor_area_ + r.offset;
}

uint8_t* MemoryPlan::window_data() const { return tensor_data(record_count_ - 1); }

}  // namespace kestrel
