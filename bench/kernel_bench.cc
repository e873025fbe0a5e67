// kestrel_kernel_bench: per-kernel throughput of every kernel table on GoogLeNet's real layer
// shapes (trainer/model/googlenet_spec.h at 224 x 224, branch outputs written into their concat
// slices), single- and multi-threaded, next to the machine's measured VNNI peak.
//
// Every configuration of a layer runs interleaved with the others (config A, B, C, A, B, C, ...)
// and the table reports medians, so a neighbour's load on a shared machine hits all alike.
//
//   kestrel_kernel_bench [--reps 30] [--threads 1,2] [--reference] [--json]
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "bench/int8_peak.h"
#include "kestrel/kernels/packed_layout.h"
#include "kestrel/kernels/reference.h"
#include "kestrel/kernels/select.h"
#include "kestrel/output_shapes.h"
#include "tools/host/kernel_workspace.h"
#include "tools/host/thread_pool.h"
#include "trainer/model/googlenet_spec.h"
#include "trainer/util/progress.h"

namespace kestrel::bench {
namespace {

using kernels::KernelTable;

enum class Op { kConv, kMaxPool, kAveragePool, kFullyConnected, kLstm };

struct Layer {
  std::string name;
  std::string kind;  // the row of the per-kind summary
  Op op = Op::kConv;
  int in_h = 0, in_w = 0, in_c = 0, out_h = 0, out_w = 0, out_c = 0;
  int kernel = 1, stride = 1, pad = 0;
  int out_pixel_stride = 0;  // > out_c for a branch written into its concat slice
  int64_t macs = 0;          // multiply-adds (conv, FC) or window elements (pools)
};

Layer Conv(const std::string& name, int h, int w, int in_c, int out_c, int kernel, int stride, int pad,
           int pixel_stride = 0) {
  Layer l;
  l.name = name;
  l.op = Op::kConv;
  l.in_h = h;
  l.in_w = w;
  l.in_c = in_c;
  l.out_c = out_c;
  l.kernel = kernel;
  l.stride = stride;
  l.pad = pad;
  l.out_h = static_cast<int>(ConvOutputSize(h, kernel, stride, pad, pad));
  l.out_w = static_cast<int>(ConvOutputSize(w, kernel, stride, pad, pad));
  l.out_pixel_stride = pixel_stride > 0 ? pixel_stride : out_c;
  l.macs = int64_t{l.out_h} * l.out_w * out_c * kernel * kernel * in_c;
  l.kind = "conv " + std::to_string(kernel) + "x" + std::to_string(kernel) +
           (stride > 1 ? "/" + std::to_string(stride) : std::string());
  return l;
}

Layer Pool(const std::string& name, Op op, int h, int w, int c, int kernel, int stride, int pad) {
  Layer l;
  l.name = name;
  l.op = op;
  l.in_h = h;
  l.in_w = w;
  l.in_c = l.out_c = c;
  l.kernel = kernel;
  l.stride = stride;
  l.pad = pad;
  // GoogLeNet's max pools round up (ceil mode), as the format allows; its average pool is global.
  l.out_h = op == Op::kAveragePool ? 1 : static_cast<int>(PoolOutputSize(h, kernel, stride, pad, pad, true));
  l.out_w = op == Op::kAveragePool ? 1 : static_cast<int>(PoolOutputSize(w, kernel, stride, pad, pad, true));
  l.out_pixel_stride = c;
  l.macs = int64_t{l.out_h} * l.out_w * c * kernel * kernel;
  l.kind = std::string(op == Op::kMaxPool ? "max pool " : "average pool ") + std::to_string(kernel) + "x" +
           std::to_string(kernel);
  return l;
}

// The backbone at 224 x 224 plus the PoseNet FC 1024 -> 2048.
std::vector<Layer> GoogLeNetLayers() {
  std::vector<Layer> layers;
  int h = 224, w = 224, c = 3;
  for (const model::StageSpec& s : model::GoogLeNetStages(1.0)) {
    if (s.kind == model::StageSpecKind::kConv) {
      layers.push_back(Conv(s.conv.name, h, w, c, s.conv.out_channels, s.conv.kernel, s.conv.stride, s.conv.padding));
      h = layers.back().out_h;
      w = layers.back().out_w;
      c = s.conv.out_channels;
    } else if (s.kind == model::StageSpecKind::kMaxPool) {
      layers.push_back(Pool(s.pool.name, Op::kMaxPool, h, w, c, s.pool.kernel, s.pool.stride, s.pool.padding));
      h = layers.back().out_h;
      w = layers.back().out_w;
    } else {
      const model::InceptionSpec& b = s.inception;
      const int total = b.out_channels();
      const std::string n = b.name + "/";
      layers.push_back(Conv(n + "1x1", h, w, c, b.ch1x1, 1, 1, 0, total));
      layers.push_back(Conv(n + "3x3_reduce", h, w, c, b.ch3x3_reduce, 1, 1, 0));
      layers.push_back(Conv(n + "3x3", h, w, b.ch3x3_reduce, b.ch3x3, 3, 1, 1, total));
      layers.push_back(Conv(n + "5x5_reduce", h, w, c, b.ch5x5_reduce, 1, 1, 0));
      layers.push_back(Conv(n + "5x5", h, w, b.ch5x5_reduce, b.ch5x5, 3, 1, 1, total));
      layers.push_back(Pool(n + "pool", Op::kMaxPool, h, w, c, 3, 1, 1));
      layers.push_back(Conv(n + "pool_proj", h, w, c, b.pool_proj, 1, 1, 0, total));
      c = total;
    }
  }
  layers.push_back(Pool("avgpool", Op::kAveragePool, h, w, c, h, 1, 0));
  Layer fc;
  fc.name = "fc 1024->2048";
  fc.kind = "fully connected";
  fc.op = Op::kFullyConnected;
  fc.in_h = fc.in_w = fc.out_h = fc.out_w = 1;
  fc.in_c = c;
  fc.out_c = fc.out_pixel_stride = 2048;
  fc.macs = int64_t{c} * 2048;
  layers.push_back(fc);
  // One step of one of the paper's two LSTM cells (64 units on the 1024 features); the sliding
  // window runs 2 L of them per frame.
  Layer lstm;
  lstm.name = "lstm 1024->64";
  lstm.kind = "lstm cell";
  lstm.op = Op::kLstm;
  lstm.in_h = lstm.in_w = lstm.out_h = lstm.out_w = 1;
  lstm.in_c = c;
  lstm.out_c = lstm.out_pixel_stride = 64;
  lstm.macs = int64_t{4 * 64} * (c + 64);
  layers.push_back(lstm);
  return layers;
}

// Random data of one layer, with per-channel requantization that keeps outputs inside the int8
// range (the requantization's cost does not depend on the values).
struct LayerData {
  std::vector<int8_t> input, weights, output;
  std::vector<uint8_t> packed;
  std::vector<int8_t> state;  // LSTM h and c
  std::vector<int32_t> bias, multiplier, shift;
};

LayerData MakeData(const Layer& l, std::mt19937& rng) {
  LayerData d;
  std::uniform_int_distribution<int> byte(-128, 127), weight(-127, 127);
  d.input.resize(size_t(l.in_h) * size_t(l.in_w) * size_t(l.in_c));
  for (int8_t& x : d.input) x = static_cast<int8_t>(byte(rng));
  d.output.assign(size_t(l.out_h) * size_t(l.out_w) * size_t(l.out_pixel_stride), 0);
  if (l.op == Op::kLstm) {
    // [4U, K] input weights then [4U, U] recurrent weights, both packed; gates of a few units.
    const int32_t rows = 4 * l.out_c;
    d.weights.resize(size_t(rows) * size_t(l.in_c + l.out_c));
    for (int8_t& x : d.weights) x = static_cast<int8_t>(weight(rng));
    for (const int32_t k : {l.in_c, l.out_c}) {
      const kernels::WeightShape shape{rows, 1, 1, k};
      kernels::PackedLayout layout;
      kernels::PackedLayoutOf(shape, &layout);
      const size_t at = d.packed.size();
      d.packed.resize(at + size_t(layout.total_bytes));
      kernels::PackWeights(d.weights.data() + (k == l.in_c ? 0 : size_t(rows) * size_t(l.in_c)), shape,
                           d.packed.data() + at);
    }
    d.state.assign(size_t(l.out_c) * 3, 0);  // h (int8) and c (int16)
    for (int32_t r = 0; r < rows; ++r) {
      d.bias.push_back(0);
      int exponent = 0;
      const double fraction = std::frexp(4096.0 / (std::sqrt(double(l.in_c)) * 74 * 73), &exponent);
      d.multiplier.push_back(static_cast<int32_t>(std::ldexp(fraction, 31)));
      d.shift.push_back(exponent);
    }
    return d;
  }
  if (l.op != Op::kConv && l.op != Op::kFullyConnected) return d;
  const int kernel = l.op == Op::kConv ? l.kernel : 1;
  const kernels::WeightShape shape{l.out_c, kernel, kernel, l.in_c};
  d.weights.resize(size_t(l.out_c) * size_t(kernel) * size_t(kernel) * size_t(l.in_c));
  for (int8_t& x : d.weights) x = static_cast<int8_t>(weight(rng));
  kernels::PackedLayout layout;
  kernels::PackedLayoutOf(shape, &layout);
  d.packed.resize(size_t(layout.total_bytes));
  kernels::PackWeights(d.weights.data(), shape, d.packed.data());
  const double acc_std = std::sqrt(double(kernel * kernel * l.in_c)) * 74 * 73;
  for (int o = 0; o < l.out_c; ++o) {
    d.bias.push_back(static_cast<int32_t>(std::uniform_int_distribution<int>(-1000, 1000)(rng)));
    int exponent = 0;
    const double fraction = std::frexp(40.0 / acc_std, &exponent);
    d.multiplier.push_back(static_cast<int32_t>(std::ldexp(fraction, 31)));
    d.shift.push_back(exponent);
  }
  return d;
}

void Run(const Layer& l, LayerData& d, const KernelTable& table, const kernels::Workspace& workspace) {
  kernels::Requantization requant;
  requant.multiplier = d.multiplier.data();
  requant.shift = d.shift.data();
  requant.count = static_cast<int32_t>(d.multiplier.size());
  requant.output_zero_point = -3;
  requant.output_min = -3;  // ReLU, as every GoogLeNet conv
  requant.output_max = 127;
  const kernels::ConstInt8View in{d.input.data(), l.in_h, l.in_w, l.in_c, l.in_c};
  const kernels::Int8View out{d.output.data(), l.out_h, l.out_w, l.out_c, l.out_pixel_stride};
  switch (l.op) {
    case Op::kConv: {
      kernels::Conv2DParams p;
      p.stride_h = p.stride_w = l.stride;
      p.pad_top = p.pad_left = l.pad;
      p.input_zero_point = -5;
      p.requant = requant;
      p.workspace = workspace;
      const kernels::ConvFilter f{d.weights.data(), d.bias.data(), l.out_c,        l.kernel,
                                  l.kernel,         l.in_c,        d.packed.data()};
      table.conv2d(p, in, f, out);
      break;
    }
    case Op::kMaxPool:
    case Op::kAveragePool: {
      kernels::Pool2DParams p;
      p.filter_h = p.filter_w = l.kernel;
      p.stride_h = p.stride_w = l.stride;
      p.pad_top = p.pad_left = l.pad;
      p.workspace = workspace;
      (l.op == Op::kMaxPool ? table.max_pool2d : table.average_pool2d)(p, in, out);
      break;
    }
    case Op::kLstm: {
      kernels::LstmCellParams p;
      p.input_size = l.in_c;
      p.units = l.out_c;
      p.input_zero_point = -5;
      p.input_multiplier = p.recurrent_multiplier = d.multiplier.data();
      p.input_shift = p.recurrent_shift = d.shift.data();
      p.hidden_multiplier = 1 << 30;
      p.hidden_shift = -22;
      p.workspace = workspace;
      kernels::PackedLayout input_layout;
      kernels::PackedLayoutOf(kernels::WeightShape{4 * l.out_c, 1, 1, l.in_c}, &input_layout);
      const kernels::LstmWeights w{d.weights.data(), d.weights.data() + size_t(4 * l.out_c) * size_t(l.in_c),
                                   d.bias.data(), d.packed.data(), d.packed.data() + input_layout.total_bytes};
      table.lstm_cell(p, d.input.data(), w, d.state.data(), reinterpret_cast<int16_t*>(d.state.data() + l.out_c),
                      d.output.data());
      break;
    }
    case Op::kFullyConnected: {
      kernels::FullyConnectedParams p;
      p.input_size = l.in_c;
      p.output_size = l.out_c;
      p.input_zero_point = -5;
      p.requant = requant;
      p.packed_weights = d.packed.data();
      p.workspace = workspace;
      table.fully_connected_int8(p, d.input.data(), d.weights.data(), d.bias.data(), d.output.data());
      break;
    }
  }
}

struct Config {
  const KernelTable* table;
  int threads;
  std::shared_ptr<host::KernelWorkspace> workspace;  // the table's scratch for these threads
  std::string label;                                 // "avx512_vnni x2"
  int reps;
};

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

int Main(int argc, char** argv) {
  CLI::App app{"Per-kernel throughput on GoogLeNet's layer shapes, against the measured int8 peak"};
  int reps = 30;
  std::vector<int> thread_counts = {1, 2};
  bool with_reference = false;
  bool json = false;
  std::string only;
  app.add_option("--reps", reps, "timed runs per layer and configuration (medians are reported)")
      ->check(CLI::Range(1, 100000));
  app.add_option("--threads", thread_counts, "thread counts to measure the optimised tables with")
      ->delimiter(',')
      ->check(CLI::Range(1, 256));
  app.add_flag("--reference", with_reference, "also time the reference kernels (3 runs per layer; slow)");
  app.add_flag("--json", json, "print JSON instead of markdown");
  app.add_option("--only", only, "time only the layers whose name contains this text");
  CLI11_PARSE(app, argc, argv);

  int32_t lstm_units = 0;
  for (const Layer& l : GoogLeNetLayers()) {
    if (l.op == Op::kLstm) lstm_units = std::max(lstm_units, l.out_c);
  }
  std::map<int, std::unique_ptr<host::ThreadPool>> pools;
  std::vector<Config> configs;
  if (with_reference) {
    configs.push_back({&kernels::ReferenceKernels(), 1,
                       std::make_shared<host::KernelWorkspace>(kernels::ReferenceKernels(), nullptr, lstm_units),
                       "reference x1", std::min(reps, 3)});
  }
  for (const kernels::KernelChoice choice : {kernels::KernelChoice::kAvx2, kernels::KernelChoice::kAvx512Vnni,
                                             kernels::KernelChoice::kNeon, kernels::KernelChoice::kNeonDot}) {
    const KernelTable* table = nullptr;
    if (!kernels::SelectKernels(choice, &table).ok()) continue;
    for (const int threads : thread_counts) {
      if (!pools.count(threads)) pools[threads] = std::make_unique<host::ThreadPool>(threads);
      WorkerPool* const workers = threads > 1 ? pools[threads].get() : nullptr;
      configs.push_back({table, threads, std::make_shared<host::KernelWorkspace>(*table, workers, lstm_units),
                         std::string(table->name) + " x" + std::to_string(threads), reps});
    }
  }

  std::vector<Layer> layers;
  for (const Layer& l : GoogLeNetLayers()) {
    if (l.name.find(only) != std::string::npos) layers.push_back(l);
  }
  std::mt19937 rng(2024);
  // ms[layer][config]
  std::vector<std::vector<double>> ms(layers.size(), std::vector<double>(configs.size(), 0));
  util::Progress progress("kernel bench", static_cast<int64_t>(layers.size()), "layers");
  for (size_t i = 0; i < layers.size(); ++i) {
    LayerData data = MakeData(layers[i], rng);
    std::vector<std::vector<double>> times(configs.size());
    for (const Config& c : configs) Run(layers[i], data, *c.table, c.workspace->get());  // warm-up
    for (int r = 0; r < reps; ++r) {
      for (size_t c = 0; c < configs.size(); ++c) {
        if (r >= configs[c].reps) continue;
        const auto start = std::chrono::steady_clock::now();
        Run(layers[i], data, *configs[c].table, configs[c].workspace->get());
        times[c].push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
      }
    }
    for (size_t c = 0; c < configs.size(); ++c) ms[i][c] = Median(times[c]);
    progress.Update(static_cast<int64_t>(i + 1), layers[i].name);
  }
  progress.Finish();

  std::vector<PeakResult> peaks;
  // Runs of about 2 ms, like the kernels' runs, so that both see a shared machine alike.
  for (const int threads : thread_counts) peaks.push_back(MeasureVnniPeak(threads, 0.002, 101));
  const double peak1 = peaks.empty() ? 0 : peaks[0].gmacs_per_second;

  nlohmann::json out;
  out["configs"] = nlohmann::json::array();
  for (const Config& c : configs) out["configs"].push_back(c.label);
  out["peak"] = nlohmann::json::array();
  for (size_t t = 0; t < thread_counts.size(); ++t) {
    out["peak"].push_back({{"threads", thread_counts[t]},
                           {"instruction", peaks[t].instruction},
                           {"gmacs_per_second", peaks[t].gmacs_per_second}});
  }
  std::map<std::string, std::vector<double>> kind_ms;
  std::map<std::string, int64_t> kind_macs;
  std::vector<std::string> kind_order;
  std::vector<double> total_ms(configs.size(), 0);
  int64_t conv_fc_macs = 0;
  for (size_t i = 0; i < layers.size(); ++i) {
    const Layer& l = layers[i];
    if (!kind_ms.count(l.kind)) {
      kind_ms[l.kind].assign(configs.size(), 0);
      kind_order.push_back(l.kind);
    }
    kind_macs[l.kind] += l.macs;
    if (l.op == Op::kConv || l.op == Op::kFullyConnected || l.op == Op::kLstm) conv_fc_macs += l.macs;
    nlohmann::json row = {{"name", l.name},
                          {"kind", l.kind},
                          {"macs", l.macs},
                          {"input", {l.in_h, l.in_w, l.in_c}},
                          {"output", {l.out_h, l.out_w, l.out_c}}};
    for (size_t c = 0; c < configs.size(); ++c) {
      kind_ms[l.kind][c] += ms[i][c];
      total_ms[c] += ms[i][c];
      row["ms"][configs[c].label] = ms[i][c];
    }
    out["layers"].push_back(row);
  }
  for (const std::string& kind : kind_order) {
    nlohmann::json row = {{"kind", kind}, {"macs", kind_macs[kind]}};
    for (size_t c = 0; c < configs.size(); ++c) row["ms"][configs[c].label] = kind_ms[kind][c];
    out["kinds"].push_back(row);
  }
  for (size_t c = 0; c < configs.size(); ++c) out["total_ms"][configs[c].label] = total_ms[c];
  out["conv_fc_macs"] = conv_fc_macs;

  if (json) {
    std::printf("%s\n", out.dump(2).c_str());
    return 0;
  }
  auto gmacs = [](int64_t macs, double ms) { return ms > 0 ? double(macs) / ms / 1e6 : 0.0; };
  for (size_t t = 0; t < thread_counts.size(); ++t) {
    std::printf("int8 peak, %d thread(s): %.1f G multiply-adds/s (%s)\n", thread_counts[t], peaks[t].gmacs_per_second,
                peaks[t].instruction.empty() ? "no VNNI on this CPU" : peaks[t].instruction.c_str());
  }
  std::printf("\n| layer | in | out | M MACs |");
  for (const Config& c : configs) std::printf(" %s ms | GMAC/s |", c.label.c_str());
  std::printf("\n|---|---|---|---|");
  for (size_t c = 0; c < configs.size(); ++c) std::printf("---|---|");
  std::printf("\n");
  for (size_t i = 0; i < layers.size(); ++i) {
    const Layer& l = layers[i];
    std::printf("| %s | %dx%dx%d | %dx%dx%d | %.1f |", l.name.c_str(), l.in_h, l.in_w, l.in_c, l.out_h, l.out_w,
                l.out_c, l.macs / 1e6);
    for (size_t c = 0; c < configs.size(); ++c) std::printf(" %.3f | %.1f |", ms[i][c], gmacs(l.macs, ms[i][c]));
    std::printf("\n");
  }
  std::printf("\n| kind | M MACs |");
  for (const Config& c : configs) std::printf(" %s ms | GMAC/s | %% of 1-thread peak |", c.label.c_str());
  std::printf("\n|---|---|");
  for (size_t c = 0; c < configs.size(); ++c) std::printf("---|---|---|");
  std::printf("\n");
  auto kind_row = [&](const std::string& name, int64_t macs, const std::vector<double>& row_ms) {
    std::printf("| %s | %.1f |", name.c_str(), macs / 1e6);
    for (size_t c = 0; c < configs.size(); ++c) {
      const double rate = gmacs(macs, row_ms[c]);
      std::printf(" %.3f | %.1f | %.0f%% |", row_ms[c], rate, peak1 > 0 ? 100 * rate / peak1 : 0.0);
    }
    std::printf("\n");
  };
  for (const std::string& kind : kind_order) kind_row(kind, kind_macs[kind], kind_ms[kind]);
  kind_row("**all layers** (conv + FC + LSTM MACs)", conv_fc_macs, total_ms);
  return 0;
}

}  // namespace
}  // namespace kestrel::bench

int main(int argc, char** argv) { return kestrel::bench::Main(argc, argv); }
