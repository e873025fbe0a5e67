// ImageNet initialisation of the backbone from files other frameworks wrote, read with OpenCV
// dnn's importers (cv::dnn::readNetFromONNX / readNetFromCaffe) and mapped onto the
// GoogLeNet convolutions in execution order.
//
// ONNX (torchvision layout, e.g. torchvision.models.googlenet exported with
// transform_input=False):
//  - Conv followed by BatchNormalization (exported with training=TrainingMode.PRESERVE): both
//    copied as they are.
//  - Conv with a bias and no BatchNormalization (torch.onnx's default eval export folds BN into
//    the conv): the conv weight is copied; BN becomes gamma 1, running mean 0, running variance
//    1 - eps (so sqrt(var + eps) = 1) and beta = the conv bias. Inference is exact; training
//    mode normalises by batch statistics again, so the filters carry over and their scale is
//    re-learnt.
//  - Layers of the auxiliary classifiers (aux1, aux2) and the classifier (fc) are skipped: the
//    PoseNet heads replace them.
// BVLC Caffe GoogLeNet (deploy.prototxt + bvlc_googlenet.caffemodel): no BatchNorm (mapped as the
// folded case above), LRN layers (pool1/norm1, conv2/norm2, which the backbone lacks: dropped),
// 5x5 convolutions in every inception's third branch where torchvision's layout has 3x3:
// rejected with the layer's name, unless crop_5x5 takes the centre 3x3 of each 5x5 kernel (lossy;
// fine-tuning must recover). BVLC weights expect BGR pixels in 0..255 minus (104, 117, 123).
//
// Input normalisation: the file's weights expect n' = (p / 255 - mean'[c]) / std'[c] in the
// file's channel order; the network is fed n = (p / 255 - mean[c]) / std[c]. conv1 absorbs the
// difference: with p / 255 = std[c] n + mean[c],
//   W1'[o][c] = W1[o][c'] * std[c] / std'[c'],   b1'[o] = sum_{c,y,x} W1[o][c'][y][x] (mean[c] - mean'[c']) / std'[c'],
// c' the file's channel for our channel c (all three for a gray network fed from a colour file).
// b1' is subtracted from BN's running mean (files with BN) or added to beta (folded). Exact
// except at the image border, where the zero padding of n is not the zero padding of n'.
#ifndef KESTREL_TRAINER_MODEL_PRETRAINED_H_
#define KESTREL_TRAINER_MODEL_PRETRAINED_H_

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "kestrel/preprocess.h"
#include "trainer/model/posenet.h"

namespace kestrel::model {

// n = (p / 255 - mean[c]) / std[c] for channel c in `order`.
struct InputNormalisation {
  std::array<float, 3> mean = {0, 0, 0};
  std::array<float, 3> std_dev = {1, 1, 1};
  ChannelOrder order = ChannelOrder::kRgb;
};

// BVLC GoogLeNet's input: BGR, 0..255, minus (104, 117, 123).
InputNormalisation BvlcNormalisation();

struct PretrainedOptions {
  std::string path;      // .onnx, or .caffemodel
  std::string prototxt;  // Caffe: default deploy.prototxt beside the .caffemodel
  bool crop_5x5 = false;
  // What the file's weights expect; unset: ONNX files expect what the network is fed, Caffe
  // files BvlcNormalisation().
  std::optional<InputNormalisation> file_normalisation;
};

struct PretrainedReport {
  int convolutions = 0;            // backbone convs initialised
  int batch_norms = 0;             // of those, with the file's own BatchNorm
  std::vector<std::string> notes;  // what was adapted (folded BN, dropped LRN, cropped 5x5, ...)
};

// Overwrites every conv and BatchNorm of `backbone` from the file. `fed` is the normalisation
// the network is fed. Throws std::runtime_error naming the file and the layer when a layer does
// not match (shape, stride, padding, missing or extra convolutions).
PretrainedReport LoadPretrainedBackbone(GoogLeNetBackbone& backbone, const PretrainedOptions& options,
                                        const InputNormalisation& fed);

}  // namespace kestrel::model

#endif  // KESTREL_TRAINER_MODEL_PRETRAINED_H_
