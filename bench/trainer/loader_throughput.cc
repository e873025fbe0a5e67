// Throughput of the batch loader: frames per second through OpenCV decode, optional rotation and
// the runtime's Preprocess, for each worker count. The consumer takes batches as fast as they
// come, so this is the most the loader can feed a training step.
//
//   loader_throughput --data ../shared/data/7scenes-redkitchen --workers 1,2 [--size 224]
//                     [--rotation 20] [--pan 15 --tilt 10] [--views 1 --view-translation 0.3
//                     --view-rotation 5 [--fixate]] [--fill black|border|mean] [--cache] [--json]
// Frames counts every sample the loader hands out: a window's rotated copy and new views too.
#include <chrono>
#include <cstdio>
#include <ctime>
#include <iostream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "trainer/data/batch_loader.h"
#include "trainer/data/unknown_fill.h"

namespace {

struct Measurement {
  int workers = 0;
  int64_t frames = 0;
  double seconds = 0;
  double wait_seconds = 0;
  double cpu_seconds = 0;  // process CPU time: steadier than wall time on a shared machine
};

Measurement Measure(const kestrel::data::Dataset& dataset, kestrel::data::LoaderOptions options, bool cache) {
  options.cache_bytes = cache ? options.cache_bytes : 0;
  kestrel::data::BatchLoader loader(dataset, kestrel::data::MakeSequences(dataset, 1, 1), options);
  if (cache) {  // fill the cache first: the measured epoch decodes nothing
    loader.StartEpoch(0);
    kestrel::data::Batch batch;
    while (loader.Next(&batch)) {
    }
  }
  Measurement m;
  m.workers = options.workers;
  const auto start = std::chrono::steady_clock::now();
  const std::clock_t cpu_start = std::clock();
  loader.StartEpoch(1);
  kestrel::data::Batch batch;
  while (loader.Next(&batch)) m.frames += int64_t(batch.batch) * batch.length;
  m.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  m.cpu_seconds = double(std::clock() - cpu_start) / CLOCKS_PER_SEC;
  m.wait_seconds = loader.EpochWaitSeconds();
  return m;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Batch loader throughput: decode + rotation + integer preprocessing");
  std::string data;
  std::string split = "train";
  std::vector<int> workers = {1, 2};
  int size = 224;
  int batch_size = 8;
  double rotation = 0;
  double pan = 0;
  double tilt = 0;
  int views = 0;
  double view_translation = 0.3;
  double view_rotation = 5;
  bool fixate = false;
  std::string fill = "black";
  bool cache = false;
  bool json = false;
  app.add_option("--data", data, "dataset folder")->required();
  app.add_option("--split", split, "train, test or all");
  app.add_option("--workers", workers, "worker counts to measure")->delimiter(',');
  app.add_option("--size", size, "square network input side");
  app.add_option("--batch", batch_size, "batch size");
  app.add_option("--rotation", rotation, "rotation augmentation (deg); 0 = none");
  app.add_option("--pan", pan, "pan range of the rotated copy (deg; needs intrinsics)");
  app.add_option("--tilt", tilt, "tilt range of the rotated copy (deg; needs intrinsics)");
  app.add_option("--views", views, "depth-warped views per window (needs intrinsics and depth)");
  app.add_option("--view-translation", view_translation, "their camera moved up to this far (m)");
  app.add_option("--view-rotation", view_rotation, "and turned up to this about each axis (deg)");
  app.add_flag("--fixate", fixate, "the moved camera first turns to what the frame's centre saw (--view-fixate)");
  app.add_option("--fill", fill, "what fills pixels a new view never saw: black, border or mean");
  app.add_flag("--cache", cache, "measure with every decoded image cached (a warm second epoch)");
  app.add_flag("--json", json, "print JSON");
  CLI11_PARSE(app, argc, argv);

  try {
    const kestrel::data::Dataset dataset = kestrel::data::LoadDataset(data, kestrel::data::ParseSplit(split));
    nlohmann::json results = nlohmann::json::array();
    for (int w : workers) {
      kestrel::data::LoaderOptions options;
      options.batch_size = batch_size;
      options.workers = w;
      options.augment_rotation_deg = rotation;
      options.augment_pan_deg = pan;
      options.augment_tilt_deg = tilt;
      options.augment_views = views;
      options.view_translation_m = view_translation;
      options.view_rotation_deg = view_rotation;
      options.view_fixate = fixate;
      options.augment_fill = kestrel::data::ParseUnknownFill(fill);
      options.input.width = size;
      options.input.height = size;
      const Measurement m = Measure(dataset, options, cache);
      const double rate = double(m.frames) / m.seconds;
      results.push_back({{"workers", m.workers},
                         {"frames", m.frames},
                         {"seconds", m.seconds},
                         {"frames_per_second", rate},
                         {"cpu_ms_per_frame", 1000 * m.cpu_seconds / double(m.frames)},
                         {"consumer_wait_seconds", m.wait_seconds}});
      if (!json) {
        std::printf(
            "workers %d: %lld frames in %.2f s = %.1f frames/s, %.2f CPU ms/frame (%dx%d, rotation %g deg, pan %g, "
            "tilt %g, %d views%s, %s)\n",
            m.workers, static_cast<long long>(m.frames), m.seconds, rate, 1000 * m.cpu_seconds / double(m.frames), size,
            size, rotation, pan, tilt, views, fixate ? " fixated" : "",
            cache ? "cached decode" : "decoding every frame");
      }
    }
    if (json) {
      std::cout << nlohmann::json{{"data", data},
                                  {"size", size},
                                  {"batch", batch_size},
                                  {"rotation_deg", rotation},
                                  {"pan_deg", pan},
                                  {"tilt_deg", tilt},
                                  {"views", views},
                                  {"view_translation_m", view_translation},
                                  {"view_rotation_deg", view_rotation},
                                  {"view_fixate", fixate},
                                  {"fill", fill},
                                  {"cache", cache},
                                  {"results", results}}
                       .dump(2)
                << "\n";
    }
  } catch (const std::exception& error) {
    std::fprintf(stderr, "loader_throughput: %s\n", error.what());
    return 1;
  }
  return 0;
}
