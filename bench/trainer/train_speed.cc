// Training speed of the libtorch network: optimiser steps (forward, loss, backward, Adam) on
// random int8 frames already in memory, so only the network is measured (the loader has its
// own benchmark, loader_throughput). bench/pytorch_train_speed.py runs the same network in
// PyTorch and calls this program between its own measurements.
//
//   train_speed [--batch 8] [--size 224] [--width 1] [--head fc] [--threads 2] [--steps 10]
//               [--warmup 2] [--json]
#include <chrono>
#include <cstdio>
#include <ctime>
#include <string>

#include <torch/torch.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "trainer/model/posenet.h"
#include "trainer/train/engine.h"
#include "trainer/train/loss.h"

namespace {

double CpuSeconds() {
  timespec t;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

}  // namespace

int main(int argc, char** argv) {
  namespace km = kestrel::model;
  namespace kt = kestrel::train;
  CLI::App app{"Training steps per second of the libtorch PoseNet on in-memory frames"};
  int batch = 8, size = 224, threads = 2, steps = 10, warmup = 2, length = 1;
  double width = 1.0;
  std::string head = "fc";
  bool json_output = false;
  app.add_option("--batch", batch, "Windows per batch")->capture_default_str();
  app.add_option("--size", size, "Input width and height")->capture_default_str();
  app.add_option("--width", width, "Width multiplier")->capture_default_str();
  app.add_option("--head", head, "fc or lstm")->capture_default_str();
  app.add_option("--sequence-length", length, "Frames per window (lstm)")->capture_default_str();
  app.add_option("--threads", threads, "libtorch threads")->capture_default_str();
  app.add_option("--steps", steps, "Measured steps")->capture_default_str();
  app.add_option("--warmup", warmup, "Steps before measuring")->capture_default_str();
  app.add_flag("--json", json_output, "One JSON object on stdout");
  CLI11_PARSE(app, argc, argv);

  const kt::Engine engine = kt::ConfigureEngine({threads, false, "cpu"});
  torch::manual_seed(1);
  km::PoseNet net(km::PoseNetOptions()
                      .width_multiplier(width)
                      .input_height(size)
                      .input_width(size)
                      .head(km::ParseHeadKind(head))
                      .input_scale(0.0186584)
                      .input_zero_point(-14));
  kt::PoseLoss loss(kt::PoseLossOptions{});
  std::vector<torch::Tensor> parameters = net->parameters();
  for (const auto& p : loss->parameters()) parameters.push_back(p);
  torch::optim::Adam adam(parameters, torch::optim::AdamOptions(1e-4).betas({0.9, 0.999}).eps(1e-8));
  net->train();

  const torch::Tensor frames = torch::randint(-128, 128, {batch, length, size, size, 3}, torch::kChar);
  const torch::Tensor positions = torch::randn({batch, length, 3});
  const torch::Tensor orientations = torch::nn::functional::normalize(
      torch::randn({batch, length, 4}), torch::nn::functional::NormalizeFuncOptions().dim(-1));
  auto step = [&] {
    const km::PoseNetOutput out = net->forward(frames);
    const kt::PoseLossTerms terms = kt::NetworkLoss(loss, out, positions, orientations, true, 0.3);
    adam.zero_grad();
    terms.total.backward();
    adam.step();
  };
  for (int i = 0; i < warmup; ++i) step();
  const double cpu_start = CpuSeconds();
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < steps; ++i) step();
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const double cpu = CpuSeconds() - cpu_start;
  const double images_per_second = static_cast<double>(steps) * batch * length / seconds;

  if (json_output) {
    const nlohmann::json j = {{"engine", "libtorch C++"},
                              {"batch", batch},
                              {"size", size},
                              {"width", width},
                              {"threads", engine.threads},
                              {"steps", steps},
                              {"seconds_per_step", seconds / steps},
                              {"cpu_seconds_per_step", cpu / steps},
                              {"images_per_second", images_per_second}};
    std::printf("%s\n", j.dump().c_str());
  } else {
    std::printf("libtorch C++: %.3f s/step (%.3f CPU s/step), %.2f images/s (batch %d, %dx%d, width %g, %d threads)\n",
                seconds / steps, cpu / steps, images_per_second, batch, size, size, width, engine.threads);
  }
  return 0;
}
