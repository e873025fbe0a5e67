// kestrel_peers: the same network on the same input in Kestrel (int8 runtime), ONNX Runtime (int8
// QDQ and float), OpenCV dnn (float, and int8 where it reads the QDQ file) and libtorch (float),
// at the same thread counts, in interleaved blocks of frames; one table out (markdown and JSON),
// plus the float parity of the float peers and the int8 cross-check of ONNX Runtime against
// Kestrel. Each round also measures the machine's int8 multiply-add peak at that thread count
// (bench/int8_peak.h), so that every row's share of the peak is a ratio of two figures taken
// side by side. bench/run_peers.sh prepares and calls it; docs/benchmark.md explains the table.
#include <onnx/onnx_pb.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/core/utility.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "bench/int8_peak.h"
#include "bench/peers/kestrel_peer.h"
#include "bench/peers/opencv_peer.h"
#include "bench/peers/ort_peer.h"
#include "bench/peers/torch_peer.h"
#include "kestrel/model_stats.h"
#include "kestrel/schema/kestrel_model_generated.h"
#include "tools/host/kernel_choice.h"
#include "tools/host/timing.h"
#include "trainer/data/bgr_frame.h"
#include "trainer/data/camera_frames.h"
#include "trainer/model_file/model_file.h"
#include "trainer/onnx/onnx_export.h"
#include "trainer/util/progress.h"

namespace kestrel::peers {
namespace {

struct Flags {
  std::string model;
  std::vector<int> threads = {1, 2};
  int frames = 50;
  int block = 10;
  int settle_ms = 100;
  int warmup = 5;
  int crosscheck_frames = 3;
  std::string kernels = "auto";
  bool reference = false;
  std::string out = "bench-out";
  std::string images;
  std::string node = "node";
  std::string ort_server = KESTREL_SOURCE_DIR "/bench/peers/ort_server.js";
};

std::string ReadFirstLine(const std::string& path, const std::string& prefix = "") {
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(prefix, 0) == 0) return prefix.empty() ? line : line.substr(line.find(':') + 2);
  }
  return "unknown";
}

std::string Fixed(double v, int digits) {
  char text[64];
  std::snprintf(text, sizeof text, "%.*f", digits, v);
  return text;
}

std::string Scientific(double v) {
  char text[64];
  std::snprintf(text, sizeof text, "%.2e", v);
  return text;
}

// How far `a` is from `reference`: max |a - ref| / max |ref| over the common elements.
double RelativeDifference(const Tensor& a, const Tensor& reference) {
  if (a.values.size() != reference.values.size()) return INFINITY;
  double diff = 0, scale = 0;
  for (size_t i = 0; i < a.values.size(); ++i) {
    diff = std::max(diff, std::abs(double(a.values[i]) - reference.values[i]));
    scale = std::max(scale, std::abs(double(reference.values[i])));
  }
  return scale > 0 ? diff / scale : diff;
}

// Position error (m) and orientation error (deg) between two [1, 7] poses (docs/architecture.md, "Errors").
std::pair<double, double> PoseError(const Tensor& a, const Tensor& b) {
  double position = 0, dot = 0;
  for (int i = 0; i < 3; ++i) position += std::pow(double(a.values[size_t(i)]) - b.values[size_t(i)], 2);
  for (int i = 3; i < 7; ++i) dot += double(a.values[size_t(i)]) * b.values[size_t(i)];
  return {std::sqrt(position), 2.0 * std::acos(std::clamp(std::abs(dot), 0.0, 1.0)) * 180.0 / M_PI};
}

// The int8 peak measured after each round of blocks: kPeakRepeats runs of kPeakSeconds (their
// median), long enough for a steady clock, short beside a round; the report takes the highest
// round.
constexpr double kPeakSeconds = 0.02;
constexpr int kPeakRepeats = 3;

struct Row {
  std::string peer;
  std::string details;
  int threads;
  std::vector<double> ms;
  std::string error;  // a peer that could not run at all
};

struct CrossCheck {
  std::string tensor;
  int64_t values = 0;
  int64_t beyond_one_lsb = 0;
  int64_t exact = 0;
  int max_difference = 0;
};

// Op types in the graph ONNX Runtime actually ran (it saved it), e.g. {"QLinearConv": 57}.
std::map<std::string, int> OperatorCounts(const std::string& onnx_path) {
  onnx::ModelProto model;
  std::ifstream in(onnx_path, std::ios::binary);
  std::map<std::string, int> counts;
  if (!in || !model.ParseFromIstream(&in)) return counts;
  for (const auto& node : model.graph().node()) ++counts[node.op_type()];
  return counts;
}

// The network as ONNX, written from the model file itself.
struct OnnxFiles {
  std::string float_model, qdq_int8, qdq_uint8, qdq_uint8_probes;
};

OnnxFiles WriteOnnxFiles(const std::string& model_path, const std::string& out) {
  const model_file::AlignedBytes bytes = model_file::ReadFileAligned(model_path);
  const std::vector<uint8_t> model_bytes(bytes.data(), bytes.data() + bytes.size());
  onnx_export::OnnxOptions qdq_uint8;
  qdq_uint8.qdq_activations = onnx_export::QdqActivations::kUint8;
  onnx_export::OnnxOptions probes = qdq_uint8;
  probes.probe_activations = true;
  const OnnxFiles files{out + "/model_float.onnx", out + "/model_qdq_int8.onnx", out + "/model_qdq_uint8.onnx",
                        out + "/model_qdq_uint8_probes.onnx"};
  onnx_export::WriteOnnx(model_bytes, onnx_export::OnnxFlavour::kFloat, files.float_model);
  onnx_export::WriteOnnx(model_bytes, onnx_export::OnnxFlavour::kQdq, files.qdq_int8);
  onnx_export::WriteOnnx(model_bytes, onnx_export::OnnxFlavour::kQdq, files.qdq_uint8, qdq_uint8);
  onnx_export::WriteOnnx(model_bytes, onnx_export::OnnxFlavour::kQdq, files.qdq_uint8_probes, probes);
  std::fprintf(stderr, "peers: ONNX files in %s\n", out.c_str());
  return files;
}

// The graph ONNX Runtime int8 saves after its optimizations, at `threads`.
std::string OptimizedOrtGraph(const std::string& out, int threads) {
  return out + "/ort_int8_optimized_" + std::to_string(threads) + ".onnx";
}

// What the peers of every thread count are made from.
struct PeerSetup {
  const Flags& flags;
  const std::string& out;
  const OnnxFiles& onnx;
  kernels::KernelChoice kernels;
  const std::vector<int8_t>& input_tensor;  // Kestrel's int8 input of the first frame
  const PeerInput& input;                   // its real values, for the other peers
  const Model& model;
  NodeProcess& node;
};

// The peers at `threads`; each that cannot run at all adds a row with its error to `failed`.
std::vector<std::unique_ptr<Peer>> MakePeers(const PeerSetup& setup, int threads, std::vector<Row>* failed) {
  const Flags& flags = setup.flags;
  std::vector<std::unique_ptr<Peer>> peers;
  auto add = [&](const std::string& label, auto make) {
    try {
      peers.push_back(make());
    } catch (const std::exception& e) {
      std::string message = e.what();
      message = message.substr(0, message.find('\n'));
      std::fprintf(stderr, "peers: %s cannot run: %s\n", label.c_str(), message.c_str());
      failed->push_back({label, "", threads, {}, message});
    }
  };
  const std::string t = std::to_string(threads);
  const OnnxFiles& onnx = setup.onnx;
  const PeerInput& input = setup.input;
  peers.push_back(std::make_unique<KestrelPeer>(flags.model, setup.kernels, threads, setup.input_tensor));
  if (flags.reference && threads == flags.threads.front()) {
    // The portable path, once: the reference kernels run on the calling thread only.
    peers.push_back(std::make_unique<KestrelPeer>(flags.model, kernels::KernelChoice::kReference, 1, setup.input_tensor,
                                                  "Kestrel int8 reference kernels"));
  }
  add("ONNX Runtime int8 (QDQ)", [&] {
    return std::make_unique<OrtPeer>(setup.node, "int8_" + t, "ONNX Runtime int8 (QDQ)", onnx.qdq_uint8, threads, input,
                                     setup.out, OptimizedOrtGraph(setup.out, threads));
  });
  add("ONNX Runtime int8 (QDQ, int8 activations)", [&] {
    return std::make_unique<OrtPeer>(setup.node, "int8_s8_" + t, "ONNX Runtime int8 (QDQ, int8 activations)",
                                     onnx.qdq_int8, threads, input, setup.out);
  });
  add("ONNX Runtime float", [&] {
    return std::make_unique<OrtPeer>(setup.node, "float_" + t, "ONNX Runtime float", onnx.float_model, threads, input,
                                     setup.out);
  });
  add("OpenCV dnn float",
      [&] { return std::make_unique<OpenCvPeer>("OpenCV dnn float", onnx.float_model, threads, input); });
  add("OpenCV dnn int8 (QDQ)",
      [&] { return std::make_unique<OpenCvPeer>("OpenCV dnn int8 (QDQ)", onnx.qdq_int8, threads, input); });
  add("libtorch float", [&] { return std::make_unique<TorchPeer>(setup.model, threads, input); });
  return peers;
}

// The int8 peaks measured after the rounds of blocks.
struct Peaks {
  std::string instruction;
  std::map<int, std::vector<double>> gmacs_per_second;  // per thread count, one per round
};

// Warm-up, then rounds: each peer runs one untimed frame and a block of timed ones, the starting
// peer rotating, until every peer has `frames` timed frames. Returns each peer's times.
std::vector<std::vector<double>> TimeInterleaved(const Flags& flags, int threads,
                                                 const std::vector<std::unique_ptr<Peer>>& peers, Peaks* peaks) {
  std::vector<std::vector<double>> ms(peers.size());
  const int rounds = (flags.frames + flags.block - 1) / flags.block;
  util::Progress progress("peers " + std::to_string(threads) + " thread(s)", rounds, "rounds");
  for (auto& peer : peers) peer->Time(flags.warmup);
  for (int r = 0; r < rounds; ++r) {
    const int block = std::min(flags.block, flags.frames - r * flags.block);
    for (size_t k = 0; k < peers.size(); ++k) {
      const size_t p = (k + size_t(r)) % peers.size();
      // ONNX Runtime's, OpenMP's and TBB's idle workers spin for a while after a run: without a
      // pause they would hold a core during the next peer's block.
      std::this_thread::sleep_for(std::chrono::milliseconds(flags.settle_ms));
      peers[p]->Time(1);
      const std::vector<double> timed = peers[p]->Time(block);
      ms[p].insert(ms[p].end(), timed.begin(), timed.end());
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(flags.settle_ms));
    const bench::PeakResult peak = bench::MeasureVnniPeak(threads, kPeakSeconds, kPeakRepeats);
    if (!peak.instruction.empty()) {
      peaks->instruction = peak.instruction;
      peaks->gmacs_per_second[threads].push_back(peak.gmacs_per_second);
    }
    if (util::Progress::Enabled()) progress.Update(r + 1);
  }
  if (util::Progress::Enabled()) progress.Finish();
  return ms;
}

// Float parity: every float peer against ONNX Runtime float; Kestrel's int8 pose too.
nlohmann::json FloatParity(const std::vector<std::unique_ptr<Peer>>& peers) {
  nlohmann::json parity = nlohmann::json::array();
  std::map<std::string, Tensors> outputs;
  for (auto& peer : peers) outputs[peer->name()] = peer->Outputs();
  const auto reference = outputs.find("ONNX Runtime float");
  if (reference == outputs.end()) return parity;
  for (const auto& [peer, tensors] : outputs) {
    if (peer == reference->first) continue;
    for (const auto& [name, tensor] : tensors) {
      const auto ref = reference->second.find(name);
      if (ref == reference->second.end()) continue;
      nlohmann::json entry = {
          {"peer", peer}, {"output", name}, {"max_relative_difference", RelativeDifference(tensor, ref->second)}};
      if (name == "pose") {
        const auto [metres, degrees] = PoseError(tensor, ref->second);
        entry["position_difference_m"] = metres;
        entry["orientation_difference_deg"] = degrees;
      }
      parity.push_back(entry);
    }
  }
  return parity;
}

// Cross-check: ONNX Runtime's int8 tensors (probes) against Kestrel's, on every input.
std::vector<CrossCheck> CrossCheckInt8(const PeerSetup& setup, KestrelPeer& kestrel,
                                       const std::vector<std::vector<int8_t>>& inputs) {
  const Model& model = setup.model;
  const std::vector<std::string> names = onnx_export::OnnxTensorNames(model);
  OrtPeer ort(setup.node, "probes", "ONNX Runtime int8 probes", setup.onnx.qdq_uint8_probes,
              setup.flags.threads.front(), setup.input, setup.out);
  std::map<int32_t, CrossCheck> by_tensor;
  std::vector<int32_t> order;
  for (const std::vector<int8_t>& input : inputs) {
    kestrel.SetInput(input);
    ort.SetInput(MakePeerInput(model, input));
    const std::map<int32_t, std::vector<int8_t>> ours = kestrel.Int8Tensors();
    const Tensors theirs = ort.Outputs();
    for (const auto& [index, values] : ours) {
      const auto probe = theirs.find(onnx_export::OnnxProbeName(names[size_t(index)]));
      if (probe == theirs.end() || probe->second.values.size() != values.size()) continue;
      const fb::Tensor& t = model.tensor(index);
      const double scale = t.quantization()->scale()->Get(0);
      const int32_t zero_point = t.quantization()->zero_point()->Get(0);
      if (by_tensor.count(index) == 0) order.push_back(index);
      CrossCheck& c = by_tensor[index];
      c.tensor = names[size_t(index)];
      for (size_t i = 0; i < values.size(); ++i) {
        const int q = static_cast<int>(std::lround(probe->second.values[i] / scale)) + zero_point;
        const int difference = std::abs(q - values[i]);
        c.values += 1;
        c.exact += difference == 0;
        c.beyond_one_lsb += difference > 1;
        c.max_difference = std::max(c.max_difference, difference);
      }
    }
  }
  std::vector<CrossCheck> crosscheck;
  for (const int32_t index : order) crosscheck.push_back(by_tensor[index]);
  return crosscheck;
}

// Everything the report is written from.
struct Measurements {
  std::string load_before, load_after;
  std::vector<Row> rows;
  nlohmann::json parity = nlohmann::json::array();
  std::map<std::string, int> ort_ops;
  Peaks peaks;
  std::vector<CrossCheck> crosscheck;
  size_t crosscheck_frames = 0;
};

// One result per row: its timing summary, or the error of a peer that could not run.
nlohmann::json TimingResults(const std::vector<Row>& rows, const ModelStats& stats) {
  nlohmann::json results = nlohmann::json::array();
  for (const Row& row : rows) {
    if (!row.error.empty()) {
      results.push_back({{"peer", row.peer}, {"threads", row.threads}, {"error", row.error}});
      continue;
    }
    const host::TimingSummary s = host::Summarize(row.ms);
    results.push_back({{"peer", row.peer},
                       {"details", row.details},
                       {"threads", row.threads},
                       {"frames", s.count},
                       {"median_ms", s.median_ms},
                       {"p99_ms", s.p99_ms},
                       {"mean_ms", s.mean_ms},
                       {"min_ms", s.min_ms},
                       {"max_ms", s.max_ms},
                       {"gmacs_per_s", double(stats.macs) / (s.median_ms * 1e6)}});
  }
  return results;
}

// The markdown timing table, with each row's multiple of ONNX Runtime int8 at its thread count.
void WriteTimingTable(const nlohmann::json& results, const std::map<int, double>& ort_int8, std::ostringstream& md) {
  md << "| runtime | threads | median ms | p99 ms | mean ms | G MAC/s | % of int8 peak | x ORT int8 | what runs |\n";
  md << "|---|---:|---:|---:|---:|---:|---:|---:|---|\n";
  for (const auto& r : results) {
    if (r.contains("error")) {
      md << "| " << r["peer"].get<std::string>() << " | " << r["threads"].get<int>() << " | - | - | - | - | - | - | "
         << "cannot run: " << r["error"].get<std::string>() << " |\n";
      continue;
    }
    const double median = r["median_ms"];
    const auto ort = ort_int8.find(r["threads"].get<int>());
    md << "| " << r["peer"].get<std::string>() << " | " << r["threads"].get<int>() << " | " << Fixed(median, 2) << " | "
       << Fixed(r["p99_ms"], 2) << " | " << Fixed(r["mean_ms"], 2) << " | " << Fixed(r["gmacs_per_s"], 1) << " | "
       << (r.contains("share_of_peak") ? Fixed(100.0 * r["share_of_peak"].get<double>(), 1) : "-") << " | "
       << (ort != ort_int8.end() ? Fixed(median / ort->second, 2) : "-") << " | " << r["details"].get<std::string>()
       << " |\n";
  }
}

void WriteParityTable(const nlohmann::json& parity, int threads, std::ostringstream& md) {
  md << "\n### Float parity (against ONNX Runtime float, " << threads << " thread(s))\n\n";
  md << "| peer | output | max abs diff / max abs | pose: position diff m | pose: orientation diff deg |\n";
  md << "|---|---|---:|---:|---:|\n";
  for (const auto& p : parity) {
    md << "| " << p["peer"].get<std::string>() << " | " << p["output"].get<std::string>() << " | "
       << Scientific(p["max_relative_difference"]) << " | "
       << (p.contains("position_difference_m") ? Scientific(p["position_difference_m"]) : "") << " | "
       << (p.contains("orientation_difference_deg") ? Scientific(p["orientation_difference_deg"]) : "") << " |\n";
  }
  md << "\n(Kestrel int8 rows are its quantization error against the float network, not a parity check.)\n";
}

// The cross-check's markdown section; returns its JSON and sets the share of values beyond one LSB.
nlohmann::json WriteCrossCheck(const std::vector<CrossCheck>& crosscheck, size_t frames, std::ostringstream& md,
                               double* beyond_one_lsb_share) {
  int64_t all = 0, beyond = 0;
  for (const CrossCheck& c : crosscheck) {
    all += c.values;
    beyond += c.beyond_one_lsb;
  }
  *beyond_one_lsb_share = all ? double(beyond) / double(all) : 0.0;
  nlohmann::json crosscheck_json = nlohmann::json::array();
  md << "\n### int8 cross-check: ONNX Runtime QDQ vs Kestrel, " << frames << " frame(s)\n\n";
  md << "Over all " << crosscheck.size()
     << " int8 tensors: " << Fixed(all ? 100.0 * double(beyond) / double(all) : 0, 3) << "% of " << all
     << " values differ by more than 1 LSB. ONNX Runtime requantizes in float and then runs "
     << "every later layer on its own results, so differences grow with depth.\n\n";
  md << "| tensor | values | exact | > 1 LSB | max LSB |\n|---|---:|---:|---:|---:|\n";
  for (const CrossCheck& c : crosscheck) {
    md << "| " << c.tensor << " | " << c.values << " | " << Fixed(100.0 * double(c.exact) / double(c.values), 2)
       << "% | " << Fixed(100.0 * double(c.beyond_one_lsb) / double(c.values), 3) << "% | " << c.max_difference
       << " |\n";
    crosscheck_json.push_back({{"tensor", c.tensor},
                               {"values", c.values},
                               {"exact_share", double(c.exact) / double(c.values)},
                               {"beyond_one_lsb_share", double(c.beyond_one_lsb) / double(c.values)},
                               {"max_lsb", c.max_difference}});
  }
  return crosscheck_json;
}

// The report: peers.md and peers.json in `out`, and the markdown on stdout.
void WriteReport(const Flags& flags, const std::string& out, const std::string& input_description,
                 const ModelStats& stats, const Measurements& m) {
  nlohmann::json results = TimingResults(m.rows, stats);
  // The highest of the rounds: a measurement that met other work can only come out low (the
  // other peers' idle threads, this machine's other tenants), so the share against it is the
  // conservative one.
  std::map<int, double> peak_gmacs;
  nlohmann::json peak_json = {{"instruction", m.peaks.instruction}, {"seconds_per_measurement", kPeakSeconds}};
  for (const auto& [threads, rates] : m.peaks.gmacs_per_second) {
    peak_gmacs[threads] = *std::max_element(rates.begin(), rates.end());
    peak_json["gmacs_per_s"][std::to_string(threads)] = peak_gmacs[threads];
    peak_json["rounds"][std::to_string(threads)] = rates;
  }
  std::map<int, double> ort_int8, kestrel_ms;
  for (auto& r : results) {
    if (!r.contains("median_ms")) continue;
    if (r["peer"] == "ONNX Runtime int8 (QDQ)") ort_int8[r["threads"]] = r["median_ms"];
    if (r["peer"] == "Kestrel int8") kestrel_ms[r["threads"]] = r["median_ms"];
    const auto peak = peak_gmacs.find(r["threads"].get<int>());
    if (peak != peak_gmacs.end()) r["share_of_peak"] = r["gmacs_per_s"].get<double>() / peak->second;
  }

  std::ostringstream md;
  md << "## Kestrel peer benchmark\n\n";
  md << "Model `" << flags.model << "`: " << Fixed(double(stats.macs) * 1e-9, 3) << " G multiply-adds per frame, "
     << stats.params << " parameters. Input: the first of " << input_description
     << ", preprocessed by Kestrel; every peer gets that same tensor (float peers its real values). Batch 1, "
     << flags.warmup << " warm-up frames, then " << flags.frames << " timed frames per peer in interleaved blocks of "
     << flags.block << " (each block after a " << flags.settle_ms << " ms pause and one untimed frame).\n\n";
  md << "CPU: " << ReadFirstLine("/proc/cpuinfo", "model name") << ", " << std::thread::hardware_concurrency()
     << " logical CPUs; load average before " << m.load_before.substr(0, 14) << ", after " << m.load_after.substr(0, 14)
     << ".\n\n";
  WriteTimingTable(results, ort_int8, md);
  if (!peak_gmacs.empty()) {
    md << "\nint8 multiply-add peak (" << m.peaks.instruction << ", the median of " << kPeakRepeats << " runs of "
       << Fixed(kPeakSeconds * 1e3, 0) << " ms after each round of blocks, the highest of the rounds):";
    for (const auto& [threads, gmacs] : peak_gmacs) md << " " << threads << " thread(s) " << Fixed(gmacs, 1) << " G/s,";
    md.seekp(-1, std::ios_base::cur);
    md << ".\n";
  }
  nlohmann::json scaling = nlohmann::json::object();
  if (kestrel_ms.size() > 1) {
    const auto first = kestrel_ms.begin();
    md << "\nKestrel int8 against " << first->first << " thread(s):";
    for (const auto& [threads, ms] : kestrel_ms) {
      if (threads == first->first) continue;
      scaling[std::to_string(threads)] = first->second / ms;
      md << " " << threads << " threads " << Fixed(first->second / ms, 2) << " x faster,";
    }
    md.seekp(-1, std::ios_base::cur);
    md << ".\n";
  }
  if (!m.ort_ops.empty()) {
    md << "\nONNX Runtime int8 ran (its optimized graph):";
    for (const auto& [type, count] : m.ort_ops) md << " " << type << " " << count << ",";
    md.seekp(-1, std::ios_base::cur);
    md << ".\n";
  }
  WriteParityTable(m.parity, flags.threads.front(), md);
  double beyond_one_lsb_share = 0;
  const nlohmann::json crosscheck_json = WriteCrossCheck(m.crosscheck, m.crosscheck_frames, md, &beyond_one_lsb_share);
  const nlohmann::json report = {{"model", flags.model},
                                 {"macs", stats.macs},
                                 {"params", stats.params},
                                 {"input", input_description},
                                 {"frames", flags.frames},
                                 {"warmup", flags.warmup},
                                 {"block", flags.block},
                                 {"settle_ms", flags.settle_ms},
                                 {"cpu", ReadFirstLine("/proc/cpuinfo", "model name")},
                                 {"load_average_before", m.load_before},
                                 {"load_average_after", m.load_after},
                                 {"results", results},
                                 {"int8_peak", peak_json},
                                 {"kestrel_speedup_over_first_thread_count", scaling},
                                 {"ort_int8_operators", m.ort_ops},
                                 {"parity", m.parity},
                                 {"crosscheck_frames", m.crosscheck_frames},
                                 {"crosscheck_beyond_one_lsb_share", beyond_one_lsb_share},
                                 {"crosscheck", crosscheck_json}};
  std::ofstream(out + "/peers.md") << md.str();
  std::ofstream(out + "/peers.json") << report.dump(2) << "\n";
  std::printf("%s\n(written to %s/peers.md and %s/peers.json)\n", md.str().c_str(), out.c_str(), out.c_str());
}

int Run(const Flags& flags) {
  namespace fs = std::filesystem;
  fs::create_directories(flags.out);
  const std::string out = fs::absolute(flags.out).string();
  Measurements m;
  m.load_before = ReadFirstLine("/proc/loadavg");
  const OnnxFiles onnx = WriteOnnxFiles(flags.model, out);

  const data::CameraFrames frames = data::LoadCameraFrames(flags.images, std::max(flags.crosscheck_frames, 1));
  const kernels::KernelChoice kernel_choice = host::ChooseKernels(flags.kernels);
  std::vector<std::vector<int8_t>> inputs;
  for (const cv::Mat& image : frames.images) inputs.push_back(KestrelInputTensor(flags.model, data::BgrFrame(image)));

  KestrelPeer kestrel(flags.model, kernel_choice, 1, inputs[0]);
  const Model& model = kestrel.model();
  const PeerInput input = MakePeerInput(model, inputs[0]);
  const ModelStats stats = ComputeModelStats(model);
  NodeProcess node(flags.node, flags.ort_server);
  const PeerSetup setup{flags, out, onnx, kernel_choice, inputs[0], input, model, node};

  for (const int threads : flags.threads) {
    cv::setNumThreads(threads);
    SetTorchThreads(threads);
    std::vector<Row> failed;
    const std::vector<std::unique_ptr<Peer>> peers = MakePeers(setup, threads, &failed);
    if (m.ort_ops.empty()) m.ort_ops = OperatorCounts(OptimizedOrtGraph(out, threads));
    const std::vector<std::vector<double>> ms = TimeInterleaved(flags, threads, peers, &m.peaks);
    for (size_t p = 0; p < peers.size(); ++p)
      m.rows.push_back({peers[p]->name(), peers[p]->details(), threads, ms[p], ""});
    for (Row& row : failed) m.rows.push_back(row);
    if (threads == flags.threads.front()) m.parity = FloatParity(peers);
  }
  m.crosscheck = CrossCheckInt8(setup, kestrel, inputs);
  m.crosscheck_frames = inputs.size();
  m.load_after = ReadFirstLine("/proc/loadavg");
  WriteReport(flags, out, frames.description, stats, m);
  return 0;
}

}  // namespace
}  // namespace kestrel::peers

int main(int argc, char** argv) {
  kestrel::peers::Flags flags;
  CLI::App app{"Kestrel against ONNX Runtime, OpenCV dnn and libtorch on the same network", "kestrel_peers"};
  app.add_option("--model", flags.model, "model file (.kestrel)")->required();
  app.add_option("--threads", flags.threads, "thread counts, each run for every peer")->capture_default_str();
  app.add_option("--frames", flags.frames, "timed frames per peer and thread count")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  app.add_option("--block", flags.block, "frames per interleaved block")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  app.add_option("--settle-ms", flags.settle_ms,
                 "pause before each block, so that the previous peer's spinning idle threads let go of the cores")
      ->check(CLI::Range(0, 10000))
      ->capture_default_str();
  app.add_option("--warmup", flags.warmup, "untimed frames per peer first")->capture_default_str();
  app.add_option("--crosscheck-frames", flags.crosscheck_frames, "frames for the int8 cross-check")
      ->check(CLI::Range(1, 150))
      ->capture_default_str();
  app.add_option("--kernels", flags.kernels, "Kestrel's kernel table: " + kestrel::host::KernelNamesHelp())
      ->capture_default_str();
  app.add_flag("--reference", flags.reference,
               "also time Kestrel's reference kernels (the portable path; about 0.9 s per GoogLeNet frame), at the "
               "first thread count");
  app.add_option("--images", flags.images, "folder of frames (default: the shared 7-Scenes frames)");
  app.add_option("--out", flags.out, "folder for the ONNX files and the report")->capture_default_str();
  app.add_option("--node", flags.node, "node executable")->capture_default_str();
  app.add_option("--ort-server", flags.ort_server, "bench/peers/ort_server.js")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  try {
    return kestrel::peers::Run(flags);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kestrel_peers: error: %s\n", e.what());
    return 1;
  }
}
