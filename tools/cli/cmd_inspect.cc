// kestrel inspect MODEL [--json] [--mode window|carried] [--window L] [--kernels K] [--threads N]
//
// Verifies a model file as the runtime loads it and prints its operators, multiply-adds,
// parameters, weight bytes, the arena a session with that kernel table and thread count needs
// (and the planner's lower bound, and the largest operator scratch in it), and the CRC status. A file the verifier
// rejects fails with its message (exit 1); a CRC mismatch is reported and gives exit 2.
#include <cinttypes>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "kestrel/memory_planner.h"
#include "kestrel/model.h"
#include "kestrel/model_stats.h"
#include "kestrel/schema/kestrel_model_generated.h"
#include "kestrel/session.h"
#include "tools/cli/commands.h"
#include "tools/cli/session_flags.h"
#include "tools/host/host_session.h"
#include "trainer/model_file/model_file.h"

namespace kestrel::tools {
namespace {

struct InspectFlags {
  std::string model;
  bool json = false;
  SessionFlags session;
  KernelFlags kernels;
};

std::string Name(const flatbuffers::String* s) { return s == nullptr ? std::string() : s->str(); }

std::vector<int32_t> Shape(const fb::Tensor& t) { return std::vector<int32_t>(t.shape()->begin(), t.shape()->end()); }

std::string ShapeText(const fb::Tensor& t) {
  std::string text = "[";
  for (uint32_t i = 0; i < t.shape()->size(); ++i) text += (i ? "," : "") + std::to_string(t.shape()->Get(i));
  return text + "]";
}

int Inspect(const InspectFlags& flags) {
  const model_file::AlignedBytes bytes = model_file::ReadFileAligned(flags.model);
  Model model;
  LoadOptions load;
  load.check_weights_crc = false;  // both reported below instead
  load.check_file_crc = false;
  const Status status = model.Load(bytes.data(), bytes.size(), load);
  if (!status.ok()) {
    // Damage that also breaks a rule is damage first: a load with the CRCs checks them before
    // any rule, so it says whether the bytes changed since they were written.
    Model checked;
    const Status with_crc = checked.Load(bytes.data(), bytes.size());
    const bool corrupt = with_crc.code() == StatusCode::kCorruptModel || with_crc.code() == StatusCode::kCorruptWeights;
    const Status& reported = corrupt ? with_crc : status;
    std::fprintf(stderr, "kestrel inspect: %s: %s: %s\n", flags.model.c_str(), StatusCodeName(reported.code()),
                 reported.message());
    if (corrupt) {
      std::fprintf(stderr, "kestrel inspect: %s: read without its CRCs it is an %s: %s\n", flags.model.c_str(),
                   StatusCodeName(status.code()), status.message());
    }
    return corrupt ? 2 : 1;
  }
  const uint32_t crc = model.ComputeWeightsCrc();
  const bool crc_ok = crc == model.fb().weights_crc32();
  // A format-3 file without its file CRC is damaged (Model::kFileCrcFormatVersion).
  uint32_t file_crc = 0;
  const bool has_file_crc = model.ComputeFileCrc(&file_crc);
  const bool file_crc_ok =
      has_file_crc ? file_crc == *model.fb().file_crc32() : model.fb().format_version() < Model::kFileCrcFormatVersion;
  const char* integrity = IntegrityCoverageName(model.integrity_coverage());
  const ModelStats stats = ComputeModelStats(model);

  SessionOptions session_options = flags.session.ToOptions();
  const std::unique_ptr<host::ThreadPool> workers = flags.kernels.Apply(&session_options);
  const kernels::KernelTable* table = nullptr;
  const Status selected = kernels::SelectKernels(session_options.kernels, &table);
  if (!selected.ok()) throw std::runtime_error(std::string("kernels: ") + selected.message());
  MemoryReport memory;
  const Status measured = host::HostSession::MeasureArena(model, session_options, &memory);
  if (!measured.ok()) throw std::runtime_error(std::string("memory plan: ") + measured.message());
  PlanOptions plan_options;
  const Status planned = Session::PlanOptionsFor(model, session_options, &plan_options);
  if (!planned.ok()) throw std::runtime_error(std::string("memory plan: ") + planned.message());

  nlohmann::json ops = nlohmann::json::array();
  for (int s = 0; s < kStageCount; ++s) {
    const Stage stage = static_cast<Stage>(s);
    for (int32_t i = 0; i < model.operator_count(stage); ++i) {
      const fb::Operator& op = model.op(stage, i);
      const OperatorStats op_stats = ComputeOperatorStats(model, op);
      const fb::Tensor& output = model.tensor(op.outputs()->Get(0));
      ops.push_back({{"stage", StageName(stage)},
                     {"index", i},
                     {"name", Name(op.name())},
                     {"type", OperatorTypeName(op.options_type())},
                     {"details", DescribeOperator(model, op).text},
                     {"inputs", std::vector<int32_t>(op.inputs()->begin(), op.inputs()->end())},
                     {"output", op.outputs()->Get(0)},
                     {"output_shape", Shape(output)},
                     {"macs", op_stats.macs},
                     {"params", op_stats.params},
                     {"weight_bytes", op_stats.weight_bytes}});
    }
  }
  const fb::InputSpec& input = *model.fb().input();
  nlohmann::json metadata = nlohmann::json::object();
  if (model.fb().metadata() != nullptr) {
    for (const fb::KeyValue* kv : *model.fb().metadata()) metadata[Name(kv->key())] = Name(kv->value());
  }

  if (flags.json) {
    nlohmann::json out = {{"model", flags.model},
                          {"file_bytes", bytes.size()},
                          {"format_version", model.fb().format_version()},
                          {"input",
                           {{"width", input.width()},
                            {"height", input.height()},
                            {"channels", input.channels()},
                            {"color_order", fb::EnumNameColorOrder(input.color_order())},
                            {"resize", fb::EnumNameResizeMode(input.resize())},
                            {"resample", fb::EnumNameResampleFilter(input.resample())}}},
                          {"tensors", model.tensor_count()},
                          {"operators", ops.size()},
                          {"head", model.has_recurrent_head() ? "lstm" : "fc"},
                          {"head_mode", HeadModeName(session_options.head_mode)},
                          {"window_length", plan_options.window_length},
                          {"sequence_length", model.fb().sequence_length()},
                          {"macs", stats.macs},
                          {"recurrent_macs", stats.recurrent_macs},
                          {"params", stats.params},
                          {"weight_bytes", stats.weight_bytes},
                          {"arena_bytes", memory.arena_bytes},
                          {"arena_lower_bound_bytes", memory.lower_bound_bytes},
                          {"arena_tensor_bytes", memory.tensor_bytes},
                          {"arena_bookkeeping_bytes", memory.bookkeeping_bytes},
                          {"arena_waste_bytes", memory.waste_bytes()},
                          {"arena_largest_scratch_bytes", memory.largest_scratch_bytes},
                          {"kernels", table->name},
                          {"threads", plan_options.threads},
                          {"crc_ok", crc_ok},
                          {"crc_stored", model.fb().weights_crc32()},
                          {"crc_computed", crc},
                          {"integrity", integrity},
                          {"file_crc_ok", file_crc_ok},
                          {"file_crc_stored", has_file_crc ? nlohmann::json(*model.fb().file_crc32()) : nullptr},
                          {"file_crc_computed", has_file_crc ? nlohmann::json(file_crc) : nullptr},
                          {"metadata", metadata},
                          {"ops", ops}};
    std::printf("%s\n", out.dump(2).c_str());
  } else {
    std::printf("%s: Kestrel model, format %u, %zu bytes\n", flags.model.c_str(), model.fb().format_version(),
                bytes.size());
    std::printf("input %dx%dx%d %s %s, resample %s; %d tensors, %zu operators; head %s, sequence_length %d\n",
                input.width(), input.height(), input.channels(), fb::EnumNameColorOrder(input.color_order()),
                fb::EnumNameResizeMode(input.resize()), fb::EnumNameResampleFilter(input.resample()),
                model.tensor_count(), ops.size(), model.has_recurrent_head() ? "lstm" : "fc",
                model.fb().sequence_length());
    std::printf("\n%-15s %4s  %-34s %-15s %-22s %-18s %14s %10s\n", "stage", "#", "name", "type", "details", "output",
                "macs", "params");
    for (const auto& op : ops) {
      const int32_t output = op["output"];
      std::printf("%-15s %4d  %-34s %-15s %-22s %-18s %14" PRId64 " %10" PRId64 "\n",
                  op["stage"].get<std::string>().c_str(), op["index"].get<int>(), op["name"].get<std::string>().c_str(),
                  op["type"].get<std::string>().c_str(), op["details"].get<std::string>().c_str(),
                  ShapeText(model.tensor(output)).c_str(), op["macs"].get<int64_t>(), op["params"].get<int64_t>());
    }
    std::printf("\nmultiply-adds   %" PRId64 " per frame (%.3f G)", stats.macs, double(stats.macs) * 1e-9);
    if (plan_options.window_length > 1) {
      std::printf("; sliding window of %d: %" PRId64, plan_options.window_length,
                  stats.macs + (plan_options.window_length - 1) * stats.recurrent_macs);
    }
    std::printf("\nparameters      %" PRId64 "\nweight bytes    %" PRId64 "\n", stats.params, stats.weight_bytes);
    std::printf("arena           %zu bytes (%s head, window %d): %zu tensors + %zu bookkeeping\n", memory.arena_bytes,
                HeadModeName(session_options.head_mode), plan_options.window_length, memory.tensor_bytes,
                memory.bookkeeping_bytes);
    std::printf(
        "lower bound     %zu bytes of tensors and scratch alive at once; planner waste %zu bytes (%.1f%%)\n",
        memory.lower_bound_bytes, memory.waste_bytes(),
        memory.lower_bound_bytes ? 100.0 * double(memory.waste_bytes()) / double(memory.lower_bound_bytes) : 0.0);
    std::printf("scratch         %zu bytes at most, for one operator's kernel (%s table, %d thread%s)\n",
                memory.largest_scratch_bytes, table->name, plan_options.threads, plan_options.threads == 1 ? "" : "s");
    if (crc_ok) {
      std::printf("weights CRC-32  0x%08x ok\n", crc);
    } else {
      std::printf("weights CRC-32  0x%08x MISMATCH (the file says 0x%08x)\n", crc, model.fb().weights_crc32());
    }
    if (!has_file_crc) {
      std::printf("file CRC-32     none%s\n", file_crc_ok ? " (a file before format 3: the weights alone are checked)"
                                                          : ", MISSING (format 3 requires it)");
    } else if (file_crc_ok) {
      std::printf("file CRC-32     0x%08x ok (every byte)\n", file_crc);
    } else {
      std::printf("file CRC-32     0x%08x MISMATCH (the file says 0x%08x)\n", file_crc, *model.fb().file_crc32());
    }
    for (const auto& [key, value] : metadata.items()) {
      std::printf("metadata        %s = %s\n", key.c_str(), value.get<std::string>().c_str());
    }
  }
  if (!crc_ok) {
    std::fprintf(stderr, "kestrel inspect: %s: corrupt weights: CRC-32 0x%08x, the file says 0x%08x\n",
                 flags.model.c_str(), crc, model.fb().weights_crc32());
    return 2;
  }
  if (!file_crc_ok) {
    std::fprintf(stderr, "kestrel inspect: %s: corrupt model: %s\n", flags.model.c_str(),
                 has_file_crc ? "the file CRC-32 does not match (a byte outside the weights changed)"
                              : "format 3 without its file CRC-32");
    return 2;
  }
  return 0;
}

}  // namespace

void AddInspectCommand(CLI::App& app) {
  auto flags = std::make_shared<InspectFlags>();
  CLI::App* command = app.add_subcommand("inspect", "Verify a model file and show its operators, cost and memory");
  command->add_option("model", flags->model, "model file (.kestrel)")->required();
  command->add_flag("--json", flags->json, "print JSON instead of a table");
  flags->session.AddTo(command);
  flags->kernels.AddTo(command);
  command->callback([flags] { ExitCode() = Inspect(*flags); });
}

}  // namespace kestrel::tools
