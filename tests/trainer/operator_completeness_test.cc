// The trainer's half of operator completeness (docs/adding-an-operator.md; the runtime's half is
// tests/runtime/operator_completeness_test.cc): the random-model generator's models hold every
// operator kind and pool kind of the schema, so every whole-network test built on them
// (tests/runtime/bit_accuracy_test.cc on every kernel table, the golden fixture) covers each; the
// independent integer reference gives the runtime's bits on every tensor of such a model; and
// the ONNX export writes every one of its operators. The exporter's mapping is checked on a
// trained network in tests/tools/export_compare_test.cc.
#include <gtest/gtest.h>
#include <onnx/onnx_pb.h>

#include <set>
#include <string>
#include <vector>

#include "kestrel/model.h"
#include "kestrel/schema/kestrel_model_generated.h"
#include "tests/support/operator_kinds.h"
#include "trainer/integer_reference/golden.h"
#include "trainer/model_file/model_file.h"
#include "trainer/model_file/random_model.h"
#include "trainer/onnx/onnx_export.h"

namespace kestrel {
namespace {

std::vector<uint8_t> TinyLstmModel() {
  model_file::RandomModelOptions options;
  options.arch = model_file::RandomModelArch::kTiny;
  options.head = model_file::RandomModelHead::kLstm;
  options.input_size = 48;
  options.width = 0.5;
  options.lstm_units = 16;
  options.sequence_length = 2;
  options.progress = false;
  return model_file::GenerateRandomModel(options);
}

TEST(OperatorCompleteness, TheRandomModelsHoldEveryKindOfTheSchema) {
  const std::vector<uint8_t> bytes = TinyLstmModel();
  const std::vector<std::string> missing = test_support::MissingOperatorKinds(*fb::GetModel(bytes.data()));
  EXPECT_TRUE(missing.empty()) << "trainer/model_file/random_model.cc makes no operator of: " << missing.front();
}

TEST(OperatorCompleteness, TheIntegerReferenceGivesTheRuntimesBitsOnEveryKind) {
  const std::vector<uint8_t> bytes = TinyLstmModel();
  const integer_reference::GoldenSet golden =
      integer_reference::MakeDeterministicGolden(bytes, HeadMode::kSlidingWindow, 0, 2, 7);
  const integer_reference::GoldenReplay replay =
      integer_reference::ReplayGolden(bytes, golden, kernels::KernelChoice::kReference, nullptr);
  EXPECT_GT(replay.compared_values, 0);
  EXPECT_EQ(replay.mismatched_values, 0) << replay.first_mismatch;
}

// Every operator becomes at least one node of both ONNX graphs, named as the operator (an
// operator written as several nodes names them "<operator>/<part>" or "<operator>:<part>").
TEST(OperatorCompleteness, TheOnnxExportWritesEveryOperator) {
  const std::vector<uint8_t> bytes = TinyLstmModel();
  const fb::Model& model = *fb::GetModel(bytes.data());
  for (const onnx_export::OnnxFlavour flavour : {onnx_export::OnnxFlavour::kFloat, onnx_export::OnnxFlavour::kQdq}) {
    onnx::ModelProto onnx_model;
    ASSERT_TRUE(onnx_model.ParseFromString(onnx_export::OnnxBytes(bytes.data(), bytes.size(), flavour)));
    std::set<std::string> nodes;
    for (const onnx::NodeProto& node : onnx_model.graph().node()) nodes.insert(node.name());
    for (const auto* list : {model.backbone(), model.head_recurrent(), model.head_readout()}) {
      for (const fb::Operator* op : *list) {
        const std::string name = op->name()->str();
        bool found = false;
        for (const std::string& node : nodes) {
          found = found || node == name || node.rfind(name + "/", 0) == 0 || node.rfind(name + ":", 0) == 0;
        }
        EXPECT_TRUE(found) << onnx_export::OnnxFlavourName(flavour) << ": no node for " << name << " ("
                           << OperatorTypeName(op->options_type()) << ")";
      }
    }
  }
}

}  // namespace
}  // namespace kestrel
