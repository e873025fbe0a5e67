// kestrel onnx --model MODEL --out FILE [--qdq [--qdq-activations int8|uint8] [--probes]]
//
// Writes the model as ONNX (trainer/onnx/onnx_export.h): the float network the int8 model
// quantizes, or with --qdq the QDQ int8 file carrying Kestrel's own scales and zero points
// (--probes also makes every int8 activation a graph output, for cross-checks).
#include <cstdio>
#include <fstream>
#include <memory>
#include <string>

#include "tools/cli/commands.h"
#include "trainer/model_file/model_file.h"
#include "trainer/onnx/onnx_export.h"
#include "trainer/util/output_paths.h"

namespace kestrel::tools {
namespace {

struct OnnxFlags {
  std::string model;
  std::string out;
  bool qdq = false;
  bool probes = false;
  std::string activations = "int8";
};

int ExportOnnx(const OnnxFlags& flags) {
  util::RequireOutputsApartFromInputs({{"--out", flags.out}}, {{"--model", flags.model}});
  util::RequireWritableOutputs({{"--out", flags.out}});
  const model_file::AlignedBytes bytes = model_file::ReadFileAligned(flags.model);
  const onnx_export::OnnxFlavour flavour =
      flags.qdq ? onnx_export::OnnxFlavour::kQdq : onnx_export::OnnxFlavour::kFloat;
  onnx_export::OnnxOptions options;
  options.probe_activations = flags.probes;
  options.qdq_activations =
      flags.activations == "uint8" ? onnx_export::QdqActivations::kUint8 : onnx_export::QdqActivations::kInt8;
  onnx_export::WriteOnnx(std::vector<uint8_t>(bytes.data(), bytes.data() + bytes.size()), flavour, flags.out, options);
  std::ifstream written(flags.out, std::ios::binary | std::ios::ate);
  std::printf("%s: ONNX (%s%s) of %s, %lld bytes\n", flags.out.c_str(), onnx_export::OnnxFlavourName(flavour),
              flags.probes ? ", int8 probes" : "", flags.model.c_str(), static_cast<long long>(written.tellg()));
  return 0;
}

}  // namespace

void AddOnnxCommand(CLI::App& app) {
  auto flags = std::make_shared<OnnxFlags>();
  CLI::App* command = app.add_subcommand("onnx", "Export a model to ONNX (float, or QDQ int8 with Kestrel's scales)");
  command->add_option("--model", flags->model, "model file (.kestrel)")->required();
  command->add_option("--out", flags->out, "ONNX file to write")->required();
  command->add_flag("--qdq", flags->qdq, "QDQ int8 (QuantizeLinear/DequantizeLinear) instead of float");
  command->add_flag("--probes", flags->probes, "with --qdq: every int8 activation is also a graph output");
  command
      ->add_option("--qdq-activations", flags->activations,
                   "with --qdq: int8 (Kestrel's own) or uint8 (q + 128: the same values, ONNX Runtime's x86 type)")
      ->check(CLI::IsMember({"int8", "uint8"}))
      ->capture_default_str();
  command->callback([flags] { ExitCode() = ExportOnnx(*flags); });
}

}  // namespace kestrel::tools
