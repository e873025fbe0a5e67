// Every operator kind of the schema has each of its parts in the runtime: a definition with its
// traits, checks, kernel parameters, cost and description (runtime/src/ops/), and a kernel in
// every kernel table this build and CPU have, the reference one and each optimized one (an
// optimized table may point at a reference kernel, but must point somewhere). With the
// compiler's exhaustive switches this is the runtime half of docs/adding-an-operator.md's
// checklist; tests/trainer/operator_completeness_test.cc is the trainer's half.
#include <gtest/gtest.h>

#include <string>

#include "kestrel/kernels/select.h"
#include "kestrel/schema/kestrel_model_generated.h"
#include "ops/operator.h"

namespace kestrel {
namespace {

TEST(OperatorCompleteness, EveryKindOfTheSchemaHasADefinition) {
  int kinds = 0;
  for (const fb::OperatorOptions type : fb::EnumValuesOperatorOptions()) {
    if (type == fb::OperatorOptions::NONE) continue;
    ++kinds;
    const std::string kind = fb::EnumNameOperatorOptions(type);
    const ops::OperatorDef* def = ops::OperatorDefOf(type);
    ASSERT_NE(def, nullptr) << kind << " has no OperatorDef (runtime/src/ops/operators.cc)";
    EXPECT_EQ(std::string(def->name) + "Options", kind) << "OperatorDefOf returns another kind's definition";
    EXPECT_STREQ(OperatorTypeName(type), def->name);
    EXPECT_NE(def->stages, 0) << kind << " may stand in no stage";
    EXPECT_NE(def->check, nullptr) << kind;
    EXPECT_NE(def->scratch, nullptr) << kind;
    EXPECT_NE(def->run, nullptr) << kind;
    EXPECT_NE(def->macs, nullptr) << kind;
    EXPECT_NE(def->describe, nullptr) << kind;
    EXPECT_NE(def->has_kernels, nullptr) << kind;
  }
  EXPECT_EQ(kinds, static_cast<int>(fb::OperatorOptions::MAX));
  EXPECT_EQ(ops::OperatorDefOf(fb::OperatorOptions::NONE), nullptr);
  const auto past_the_union = static_cast<fb::OperatorOptions>(static_cast<uint8_t>(fb::OperatorOptions::MAX) + 1);
  EXPECT_EQ(ops::OperatorDefOf(past_the_union), nullptr);
}

TEST(OperatorCompleteness, EveryKernelTableRunsEveryKind) {
  int tables = 0;
  for (const kernels::KernelChoice choice :
       {kernels::KernelChoice::kReference, kernels::KernelChoice::kAvx2, kernels::KernelChoice::kAvx512Vnni,
        kernels::KernelChoice::kNeon, kernels::KernelChoice::kNeonDot}) {
    const kernels::KernelTable* table = nullptr;
    if (!kernels::SelectKernels(choice, &table).ok()) continue;  // not in this build, or not on this CPU
    ++tables;
    for (const fb::OperatorOptions type : fb::EnumValuesOperatorOptions()) {
      const ops::OperatorDef* def = ops::OperatorDefOf(type);
      if (def == nullptr) continue;  // NONE; the test above covers the others
      EXPECT_TRUE(def->has_kernels(*table)) << "kernel table '" << table->name << "' lacks a kernel of " << def->name;
    }
  }
  EXPECT_GE(tables, 1);
}

// The traits the planner and the verifier read, as the format defines them
// (docs/model-format.md, "Operators").
TEST(OperatorCompleteness, TraitsAreTheFormats) {
  EXPECT_EQ(ops::kConv2D.stages, ops::StageBit(Stage::kBackbone));
  EXPECT_EQ(ops::kLstmCell.stages, ops::StageBit(Stage::kRecurrent));
  EXPECT_EQ(ops::kFullyConnected.stages, ops::StageBit(Stage::kBackbone) | ops::StageBit(Stage::kReadout));
  EXPECT_EQ(ops::kPoseOutput.stages, ops::StageBit(Stage::kReadout));
  EXPECT_EQ(ops::kConcat.input_count, 0u);
  EXPECT_EQ(ops::kLstmCell.input_count, 6u);
  EXPECT_TRUE(ops::kConv2D.output_may_be_concat_slice);
  EXPECT_TRUE(ops::kPool2D.output_may_be_concat_slice);
  EXPECT_FALSE(ops::kFullyConnected.output_may_be_concat_slice);
}

}  // namespace
}  // namespace kestrel
