// Batches of preprocessed int8 frames with their labels, made by worker threads.
//
// An epoch is a fixed plan of samples: every window once as is and, with rotation augmentation,
// once more rotated by an angle drawn from U(-deg, deg) (one angle for the whole window, as a
// rolled camera would film it); shuffled when asked. The plan, every angle and every crop offset
// are drawn from (seed, epoch, sample) alone, and batches come out in plan order, so the
// batches are the same for any worker count and thread timing, and an epoch can be replayed
// (resume) from its number.
//
// The rotated copy turns the camera about its centre: by a roll alone (the paper's), or with
// pan and tilt ranges by R = Ry(pan) Rx(tilt) Rz(roll) (geometry::CameraRotation), each angle
// drawn from its own range. With augment_views N, each window gets N more samples seen from a
// camera moved by up to view_translation_m and turned by up to view_rotation_deg about each axis
// (one move for the whole window, in each frame's camera axes), synthesized from the frame's
// depth (data::WarpToPose). With view_fixate the moved camera first turns to keep looking at the
// point its frame's centre saw (at the median depth of the frame's central half), and then by the
// drawn turn: the frame's content seen again from elsewhere, as a later pass of a recording sees
// it. Every draw comes from (seed, epoch, sample) as above.
//
// Per sample and frame: decode once with OpenCV (cached in memory within `cache_bytes`, depth
// images too), make the new view from the ORIGINAL image (a roll: cv::warpAffine about the
// image centre, square pixels, label geometry::RollCamera; a 3-D turn: data::RotateView, label
// geometry::MoveCamera; a moved camera: data::WarpToPose), then kestrel::Preprocess, the onboard
// function, writes the int8 input.
#ifndef KESTREL_TRAINER_DATA_BATCH_LOADER_H_
#define KESTREL_TRAINER_DATA_BATCH_LOADER_H_

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "trainer/data/dataset.h"
#include "trainer/data/input_config.h"
#include "trainer/data/unknown_fill.h"

namespace kestrel::data {

struct LoaderOptions {
  int batch_size = 8;
  bool shuffle = true;
  uint64_t seed = 0;
  int workers = 2;                  // 0: the consumer's thread makes each batch inside Next
  int queue_capacity = 4;           // batches made ahead of the consumer, at most
  double augment_rotation_deg = 0;  // roll range of the rotated copy; paper: 20
  double augment_pan_deg = 0;       // pan and tilt ranges of the rotated copy (need intrinsics)
  double augment_tilt_deg = 0;
  UnknownFill augment_fill = UnknownFill::kBlack;  // pixels of a new view the old one never saw
  int augment_views = 0;                           // depth-synthesized samples per window and epoch
  double view_translation_m = 0;                   // their camera moved up to this far (uniform in a ball) ...
  double view_rotation_deg = 0;                    // ... and turned by up to this about each of its axes
  bool view_fixate = false;                        // ... after turning to the point its frame's centre saw
  bool random_crop = true;                         // InputResize::kCrop: random (true) or centred (false) crops
  InputConfig input;
  // Drop the last, smaller batch of an epoch. Without it the last batch holds the rest, and an
  // epoch never ends on a batch of one sample: a lone last sample joins the batch before it
  // (batch_size + 1 samples), because BatchNorm in training mode needs more than one value per
  // channel, which one frame at a 1x1 feature map does not give. The plan stays a function of
  // (seed, epoch) alone, so a resumed epoch replays the same batches.
  bool drop_last = false;
  size_t cache_bytes = size_t{2} << 30;  // decoded images kept in memory, at most
  // Data-parallel training: every batch of n samples (batch_size, or fewer at an epoch's end)
  // is cut into `shards` contiguous parts, part k holding its samples [k n / shards,
  // (k + 1) n / shards) (rounded down), and this loader makes part `shard` only. The plan and
  // the batch count stay those of the whole batches: the parts of every shard together are
  // exactly the batches of an unsharded loader. A part is empty when n < shards.
  int shards = 1;
  int shard = 0;
};

// Where one frame of a batch came from.
struct FrameRef {
  size_t frame_index = 0;   // into Dataset::frames
  size_t window_index = 0;  // into the windows given to the loader
  double rotation_deg = 0;  // roll: counter-clockwise on screen (getRotationMatrix2D's sign)
  double pan_deg = 0;       // geometry::CameraRotation's angles (rotated copies)
  double tilt_deg = 0;
  int view = -1;   // which synthesized view of the window, -1 for none
  int crop_x = 0;  // crop window in the resized frame (kCrop), 0 for kWholeView
  int crop_y = 0;
};

// Element [b][l] of a window-major batch is sample b, step l.
struct Batch {
  int batch = 0;
  int length = 0;
  int height = 0;
  int width = 0;
  int channels = 0;
  std::vector<int8_t> images;       // batch * length * height * width * channels, NHWC per frame
  std::vector<float> positions;     // batch * length * 3: camera centre (m)
  std::vector<float> orientations;  // batch * length * 4: q_wc as (w, x, y, z), w >= 0
  std::vector<FrameRef> frames;     // batch * length
  int whole_batch = 0;              // samples of the whole batch this part was cut from (shards)
  double wait_seconds = 0;          // how long Next waited for this batch
};

// One consumer thread calls StartEpoch and Next; the workers are the loader's own.
class BatchLoader {
 public:
  // All windows must have the same length. The loader keeps references to `dataset`; it must
  // outlive the loader. Throws std::invalid_argument for bad options or windows, and for new
  // views of frames that lack what they need (intrinsics for pan and tilt; intrinsics and depth
  // for augment_views); std::runtime_error when the system refuses a worker thread.
  BatchLoader(const Dataset& dataset, std::vector<Window> windows, LoaderOptions options);
  ~BatchLoader();
  BatchLoader(const BatchLoader&) = delete;
  BatchLoader& operator=(const BatchLoader&) = delete;

  // Starts epoch `epoch` (any order; an unfinished epoch is abandoned). Next starts epoch 0
  // when no epoch was started.
  void StartEpoch(int64_t epoch);

  // The next batch of the current epoch; false at its end. Throws std::runtime_error when a
  // frame cannot be read or preprocessed (naming the image).
  bool Next(Batch* batch);

  // Windows times (1 + 1 with a rotated copy + augment_views).
  int64_t SamplesPerEpoch() const;
  // Whole batches of batch_size, the rest in one more (LoaderOptions::drop_last).
  int64_t BatchesPerEpoch() const;
  // Seconds Next spent waiting for data in the current epoch (sum of Batch::wait_seconds).
  double EpochWaitSeconds() const;
  const LoaderOptions& options() const;

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace kestrel::data

#endif  // KESTREL_TRAINER_DATA_BATCH_LOADER_H_
