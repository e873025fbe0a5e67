// The memory planner: exact arena size, no two live tensors share bytes, concat branches are
// channel slices, the lower bound is a bound, each operator's scratch is its step's alone, and
// all bookkeeping fits in the arena.
#include "kestrel/memory_planner.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <string>
#include <vector>

#include "kestrel/schema/kestrel_model_generated.h"
#include "kestrel/session.h"
#include "model_test_support.h"

namespace kestrel {
namespace {

using model_file::RandomModelHead;
using testing::LoadedModel;
using testing::SmallModel;

PlanOptions Window(int32_t length) {
  PlanOptions options;
  options.window_length = length;
  return options;
}

MemoryReport Measure(const Model& model, const PlanOptions& options) {
  model_file::AlignedBytes scratch(MemoryPlan::BookkeepingBytes(model));
  MemoryReport report;
  const Status status = MemoryPlan::Measure(model, options, scratch.data(), scratch.size(), &report);
  EXPECT_TRUE(status.ok()) << status.message();
  return report;
}

TEST(MemoryPlanner, ArenaSizeIsExact) {
  for (const RandomModelHead head : {RandomModelHead::kLstm, RandomModelHead::kFullyConnected}) {
    const LoadedModel loaded(SmallModel(head));
    const MemoryReport need = Measure(loaded.model, Window(3));
    model_file::AlignedBytes arena(need.arena_bytes);
    MemoryPlan plan;
    const Status ok = plan.Create(loaded.model, Window(3), arena.data(), need.arena_bytes);
    ASSERT_TRUE(ok.ok()) << ok.message();
    EXPECT_EQ(plan.report().arena_bytes, need.arena_bytes);
    EXPECT_EQ(plan.report().arena_bytes, plan.report().bookkeeping_bytes + plan.report().tensor_bytes);

    MemoryPlan short_plan;
    const Status too_small = short_plan.Create(loaded.model, Window(3), arena.data(), need.arena_bytes - 1);
    EXPECT_EQ(too_small.code(), StatusCode::kArenaTooSmall);
    const std::string message = too_small.message();
    EXPECT_NE(message.find(std::to_string(need.arena_bytes - 1)), std::string::npos) << message;
    EXPECT_NE(message.find("needs " + std::to_string(need.arena_bytes)), std::string::npos) << message;
    EXPECT_FALSE(short_plan.planned());
    EXPECT_EQ(short_plan.report().arena_bytes, need.arena_bytes);  // still says what it needs
  }
}

TEST(MemoryPlanner, SessionInitNeedsExactlyTheMeasuredArena) {
  const LoadedModel loaded(SmallModel(RandomModelHead::kLstm));
  const SessionOptions options;
  model_file::AlignedBytes scratch(MemoryPlan::BookkeepingBytes(loaded.model));
  MemoryReport need;
  ASSERT_TRUE(Session::Measure(loaded.model, options, scratch.data(), scratch.size(), &need).ok());
  model_file::AlignedBytes arena(need.arena_bytes);
  Session session;
  EXPECT_EQ(session.Init(loaded.model, options, arena.data(), need.arena_bytes - 1).code(), StatusCode::kArenaTooSmall);
  EXPECT_TRUE(session.Init(loaded.model, options, arena.data(), need.arena_bytes).ok());
}

TEST(MemoryPlanner, RejectsUnusableArenas) {
  const LoadedModel loaded(SmallModel(RandomModelHead::kLstm));
  model_file::AlignedBytes arena(MemoryPlan::BookkeepingBytes(loaded.model) + 64);
  MemoryPlan plan;
  EXPECT_EQ(plan.Create(loaded.model, PlanOptions(), arena.data() + 8, arena.size() - 8).code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(plan.Create(loaded.model, PlanOptions(), nullptr, 1000).code(), StatusCode::kInvalidArgument);
  const Status tiny = plan.Create(loaded.model, PlanOptions(), arena.data(), 64);
  EXPECT_EQ(tiny.code(), StatusCode::kArenaTooSmall);
  EXPECT_NE(std::string(tiny.message()).find("bookkeeping"), std::string::npos) << tiny.message();
  EXPECT_EQ(plan.Create(loaded.model, Window(-1), arena.data(), arena.size()).code(), StatusCode::kInvalidArgument);
  Model unloaded;
  EXPECT_EQ(plan.Create(unloaded, PlanOptions(), arena.data(), arena.size()).code(), StatusCode::kInvalidArgument);
}

// Every pair of tensors alive at the same step occupies disjoint bytes (slices: inside their
// concat output), every offset is aligned, everything lies inside the tensor area.
TEST(MemoryPlanner, LiveTensorsNeverOverlap) {
  for (const RandomModelHead head : {RandomModelHead::kLstm, RandomModelHead::kFullyConnected}) {
    const LoadedModel loaded(SmallModel(head));
    const Model& model = loaded.model;
    const MemoryReport need = Measure(model, Window(3));
    model_file::AlignedBytes arena(need.arena_bytes);
    MemoryPlan plan;
    ASSERT_TRUE(plan.Create(model, Window(3), arena.data(), arena.size()).ok());
    const uint8_t* area = arena.data() + need.bookkeeping_bytes;
    struct Block {
      int32_t tensor;
      size_t begin, end;
    };
    std::vector<Block> blocks;
    for (int32_t t = 0; t < model.tensor_count(); ++t) {
      const uint8_t* data = plan.tensor_data(t);
      if (model.tensor(t).buffer() != 0) {
        EXPECT_EQ(data, nullptr);
        continue;
      }
      if (data == nullptr) continue;
      // A channel slice is interleaved with its siblings: it spans its concat output's bytes.
      const int32_t owner = plan.slice_of(t) < 0 ? t : plan.slice_of(t);
      const size_t begin = size_t(plan.tensor_data(owner) - area);
      const size_t end = begin + TensorBytes(model.tensor(owner));
      EXPECT_LE(end, need.tensor_bytes) << "tensor " << t;
      EXPECT_EQ(begin % MemoryPlan::kAlignment, 0u) << "tensor " << t;
      blocks.push_back({t, begin, end});
    }
    const size_t window_begin = size_t(plan.window_data() - area);
    const size_t window_bytes = 3 * TensorBytes(model.tensor(model.feature_tensor()));
    for (const Block& a : blocks) {
      EXPECT_TRUE(a.end <= window_begin || window_begin + window_bytes <= a.begin) << "tensor " << a.tensor;
      for (const Block& b : blocks) {
        if (a.tensor >= b.tensor) continue;
        const bool together = plan.first_step(a.tensor) <= plan.last_step(b.tensor) &&
                              plan.first_step(b.tensor) <= plan.last_step(a.tensor);
        const bool related = plan.slice_of(a.tensor) == b.tensor || plan.slice_of(b.tensor) == a.tensor ||
                             (plan.slice_of(a.tensor) >= 0 && plan.slice_of(a.tensor) == plan.slice_of(b.tensor));
        if (together && !related) {
          EXPECT_TRUE(a.end <= b.begin || b.end <= a.begin) << "tensors " << a.tensor << " and " << b.tensor;
        }
      }
    }
  }
}

TEST(MemoryPlanner, ConcatBranchesAreChannelSlices) {
  const LoadedModel loaded(SmallModel(RandomModelHead::kLstm));
  const Model& model = loaded.model;
  const MemoryReport need = Measure(model, PlanOptions());
  model_file::AlignedBytes arena(need.arena_bytes);
  MemoryPlan plan;
  ASSERT_TRUE(plan.Create(model, PlanOptions(), arena.data(), arena.size()).ok());
  int concats = 0;
  for (int32_t i = 0; i < model.operator_count(Stage::kBackbone); ++i) {
    const fb::Operator& op = model.op(Stage::kBackbone, i);
    if (op.options_type() != fb::OperatorOptions::ConcatOptions) continue;
    ++concats;
    const int32_t output = op.outputs()->Get(0);
    const int32_t channels = model.tensor(output).shape()->Get(3);
    int32_t channel = 0;
    for (const int32_t input : *op.inputs()) {
      // Every inception branch ends in a conv read only by the concat.
      EXPECT_EQ(plan.slice_of(input), output);
      EXPECT_EQ(plan.tensor_data(input), plan.tensor_data(output) + channel);
      EXPECT_EQ(plan.pixel_stride(input), channels);
      EXPECT_LE(plan.first_step(output), plan.first_step(input));
      channel += model.tensor(input).shape()->Get(3);
    }
  }
  EXPECT_EQ(concats, 2);
}

TEST(MemoryPlanner, LowerBoundIsABoundAndStateLivesForever) {
  const LoadedModel loaded(SmallModel(RandomModelHead::kLstm));
  const Model& model = loaded.model;
  const MemoryReport carried = Measure(model, PlanOptions());
  const MemoryReport window = Measure(model, Window(3));
  for (const MemoryReport& r : {carried, window}) {
    EXPECT_LE(r.lower_bound_bytes, r.tensor_bytes);
    EXPECT_EQ(r.waste_bytes(), r.tensor_bytes - r.lower_bound_bytes);
  }
  // The window ring is alive at every step, so it raises the bound by exactly its size.
  const size_t feature = TensorBytes(model.tensor(model.feature_tensor()));
  EXPECT_EQ(window.lower_bound_bytes, carried.lower_bound_bytes + 3 * feature);

  model_file::AlignedBytes arena(carried.arena_bytes);
  MemoryPlan plan;
  ASSERT_TRUE(plan.Create(model, PlanOptions(), arena.data(), arena.size()).ok());
  int32_t steps = 0;
  for (int s = 0; s < kStageCount; ++s) steps += model.operator_count(static_cast<Stage>(s));
  for (int32_t t = 0; t < model.tensor_count(); ++t) {
    if (!model.tensor(t).is_state()) continue;
    EXPECT_EQ(plan.first_step(t), 0);
    EXPECT_EQ(plan.last_step(t), steps - 1);
  }
  EXPECT_EQ(plan.first_step(model.input_tensor()), 0);
  EXPECT_EQ(plan.last_step(model.output_tensor()), steps - 1);
}

// Each operator that runs tasks gets a slot per thread, 64-byte aligned, the LSTM cell its gate
// rows after them, in bytes no tensor alive at that step uses; the others get none. Both
// figures of the report count the scratch.
TEST(MemoryPlanner, OperatorScratchIsItsStepsAlone) {
  const LoadedModel loaded(SmallModel(RandomModelHead::kLstm));
  const Model& model = loaded.model;
  PlanOptions options = Window(3);
  options.scratch = kernels::KernelScratch{1024, 10};
  options.threads = 3;
  const MemoryReport none = Measure(model, Window(3));
  const MemoryReport need = Measure(model, options);
  EXPECT_EQ(none.largest_scratch_bytes, 0u);
  EXPECT_GE(need.largest_scratch_bytes, 3u * 1024);
  EXPECT_GE(need.lower_bound_bytes, none.lower_bound_bytes + 3 * 1024);
  EXPECT_LE(need.lower_bound_bytes, need.tensor_bytes);

  model_file::AlignedBytes arena(need.arena_bytes);
  MemoryPlan plan;
  ASSERT_TRUE(plan.Create(model, options, arena.data(), arena.size()).ok());
  const uint8_t* const arena_end = arena.data() + arena.size();
  int32_t step = 0;
  int32_t with_scratch = 0;
  for (int s = 0; s < kStageCount; ++s) {
    const Stage stage = static_cast<Stage>(s);
    for (int32_t i = 0; i < model.operator_count(stage); ++i, ++step) {
      const fb::Operator& op = model.op(stage, i);
      const kernels::Workspace w = plan.workspace(step);
      EXPECT_EQ(w.workers, nullptr);
      const fb::OperatorOptions type = op.options_type();
      if (type == fb::OperatorOptions::ConcatOptions || type == fb::OperatorOptions::PoseOutputOptions) {
        EXPECT_EQ(w.tasks, nullptr) << "step " << step;
        continue;
      }
      ++with_scratch;
      ASSERT_NE(w.tasks, nullptr) << "step " << step;
      EXPECT_EQ(reinterpret_cast<uintptr_t>(w.tasks) % 64, 0u);
      EXPECT_EQ(w.task_bytes, 1024u);
      EXPECT_EQ(w.TaskScratch(2), w.tasks + 2048);
      size_t shared = 0;
      if (type == fb::OperatorOptions::LstmCellOptions)
        shared = 4 * size_t(model.tensor(op.inputs()->Get(4)).shape()->Get(1)) * 10;
      EXPECT_EQ(w.shared, w.tasks + 3 * 1024);
      const uint8_t* const begin = w.tasks;
      const uint8_t* const end = w.shared + shared;
      EXPECT_GE(begin, arena.data());
      EXPECT_LE(end, arena_end);
      for (int32_t t = 0; t < model.tensor_count(); ++t) {
        const uint8_t* data = plan.tensor_data(t);
        if (data == nullptr || plan.first_step(t) > step || plan.last_step(t) < step) continue;
        const uint8_t* data_end = data + TensorBytes(model.tensor(t));
        EXPECT_TRUE(data_end <= begin || end <= data) << "step " << step << " scratch overlaps tensor " << t;
      }
      if (plan.window_data() != nullptr) {
        const uint8_t* window_end = plan.window_data() + 3 * TensorBytes(model.tensor(model.feature_tensor()));
        EXPECT_TRUE(window_end <= begin || end <= plan.window_data()) << "step " << step;
      }
    }
  }
  EXPECT_GT(with_scratch, 3);
}

TEST(MemoryPlanner, RefusesThreadCountsAndSlotSizesItCannotPlace) {
  const LoadedModel loaded(SmallModel(RandomModelHead::kLstm));
  model_file::AlignedBytes scratch(MemoryPlan::BookkeepingBytes(loaded.model));
  MemoryReport report;
  PlanOptions options;
  options.threads = 0;
  Status status = MemoryPlan::Measure(loaded.model, options, scratch.data(), scratch.size(), &report);
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(std::string(status.message()).find("threads 0"), std::string::npos) << status.message();
  options.threads = 2;
  options.scratch.task_bytes = 100;
  status = MemoryPlan::Measure(loaded.model, options, scratch.data(), scratch.size(), &report);
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(std::string(status.message()).find("task_bytes 100"), std::string::npos) << status.message();
}

}  // namespace
}  // namespace kestrel
