// `kestrel import colmap`: a COLMAP reconstruction (trainer/import/colmap_model.h) as a Kestrel
// dataset (trainer/import/imported_dataset.h), in Kestrel's conventions: camera centre
// c = -R_cw^T t, q_wc = conj(q_cw) with w >= 0, and optionally moved into metres and a chosen
// world frame by a similarity, X' = s R X + t.
#ifndef KESTREL_TRAINER_IMPORT_COLMAP_IMPORT_H_
#define KESTREL_TRAINER_IMPORT_COLMAP_IMPORT_H_

#include <filesystem>
#include <string>

#include "trainer/import/bad_rows.h"
#include "trainer/import/imported_dataset.h"

namespace kestrel::import {

struct ColmapImportOptions {
  std::filesystem::path model;   // COLMAP's sparse/0 folder
  std::filesystem::path images;  // the folder the model's image names are relative to
  std::filesystem::path out;
  // The similarity: a scale alone (the world frame stays COLMAP's), or one fitted (Umeyama)
  // to reference points: a file of "NAME X Y Z" lines, the known camera centre of image NAME
  // in the target frame (metres), at least 3 not on one line. Not both.
  double scale = 1.0;
  std::filesystem::path reference;
  // COLMAP's dense/stereo/depth_maps folder: each image's depth map, when there is one, is
  // listed in cameras.json (its values times the similarity's scale are metres). Empty: none.
  std::filesystem::path depth_maps;
  SplitOptions split;
  bool skip_bad = false;
};

struct Similarity {
  double scale = 1.0;
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  int reference_points = 0;    // 0: --scale
  double reference_rms_m = 0;  // of the fitted centres against the reference points
  double reference_max_m = 0;
};

struct ColmapImportReport {
  bool binary = false;
  int cameras = 0;
  int images = 0;  // in the model
  Similarity similarity;
  WrittenDataset written;
  BadRows bad;  // left out (skip_bad)
};

// Throws std::runtime_error naming file and line of what cannot be used (every bad row, unless
// skip_bad leaves them out).
ColmapImportReport ImportColmap(const ColmapImportOptions& options);

}  // namespace kestrel::import

#endif  // KESTREL_TRAINER_IMPORT_COLMAP_IMPORT_H_
