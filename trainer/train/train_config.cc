#include "trainer/train/train_config.h"

#include "kestrel/model.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <set>
#include <stdexcept>
#include <string>
#include <type_traits>

namespace kestrel::train {
namespace {

using nlohmann::json;

std::string ToString(ChannelOrder order) {
  return order == ChannelOrder::kRgb ? "rgb" : order == ChannelOrder::kBgr ? "bgr" : "gray";
}

ChannelOrder ParseChannelOrder(const std::string& name) {
  if (name == "rgb") return ChannelOrder::kRgb;
  if (name == "bgr") return ChannelOrder::kBgr;
  if (name == "gray") return ChannelOrder::kGray;
  throw std::invalid_argument("unknown channel order '" + name + "' (rgb, bgr, gray)");
}

// Enumerations travel as their names.
json Encode(data::DatasetFormat v) { return data::ToString(v); }
json Encode(data::InputResize v) { return data::ToString(v); }
json Encode(ResampleFilter v) { return data::ToString(v); }
json Encode(ChannelOrder v) { return ToString(v); }
json Encode(model::HeadKind v) { return model::ToString(v); }
json Encode(LossKind v) { return ToString(v); }
json Encode(LossNorm v) { return ToString(v); }
json Encode(LrSchedule v) { return ToString(v); }
json Encode(TrainCrop v) { return ToString(v); }
json Encode(ValSelection v) { return ToString(v); }
json Encode(data::UnknownFill v) { return data::ToString(v); }
template <typename T>
json Encode(const T& v) {
  return json(v);
}

void Decode(const json& j, data::DatasetFormat* v) { *v = data::ParseDatasetFormat(j.get<std::string>()); }
void Decode(const json& j, data::InputResize* v) { *v = data::ParseInputResize(j.get<std::string>()); }
void Decode(const json& j, ResampleFilter* v) { *v = data::ParseResampleFilter(j.get<std::string>()); }
void Decode(const json& j, ChannelOrder* v) { *v = ParseChannelOrder(j.get<std::string>()); }
void Decode(const json& j, model::HeadKind* v) { *v = model::ParseHeadKind(j.get<std::string>()); }
void Decode(const json& j, LossKind* v) { *v = ParseLossKind(j.get<std::string>()); }
void Decode(const json& j, LossNorm* v) { *v = ParseLossNorm(j.get<std::string>()); }
void Decode(const json& j, LrSchedule* v) { *v = ParseLrSchedule(j.get<std::string>()); }
void Decode(const json& j, TrainCrop* v) { *v = ParseTrainCrop(j.get<std::string>()); }
void Decode(const json& j, ValSelection* v) { *v = ParseValSelection(j.get<std::string>()); }
void Decode(const json& j, data::UnknownFill* v) { *v = data::ParseUnknownFill(j.get<std::string>()); }
template <typename T, typename = void>
struct IsNumberList : std::false_type {};
template <typename T>
struct IsNumberList<T, std::enable_if_t<std::is_floating_point_v<typename T::value_type>>> : std::true_type {};

// No key means infinity or NaN, and JSON cannot say them (nlohmann reads 1e999 as infinity; a
// flag gives what it parsed), so a value that is not finite is refused, not stored as null.
template <typename T>
void RequireFinite(const T& value) {
  if constexpr (std::is_floating_point_v<T>) {
    if (!std::isfinite(value)) throw std::invalid_argument("must be a finite number, not " + std::to_string(value));
  } else if constexpr (IsNumberList<T>::value) {
    for (const auto& element : value) RequireFinite(element);
  }
}

template <typename T>
void Decode(const json& j, T* v) {
  // nlohmann converts between number types silently; a fraction for an integer key is an error.
  if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) {
    if (!j.is_number_integer()) throw std::invalid_argument("expected an integer, got " + j.dump());
  }
  T value = j.get<T>();
  RequireFinite(value);
  *v = std::move(value);
}

// The one list of (key, member): both directions walk it.
template <typename Config, typename Visitor>
void VisitFields(Config& c, Visitor&& visit) {
  visit("data", c.data);
  visit("format", c.format);
  visit("skip_bad", c.skip_bad);
  visit("input_width", c.input.width);
  visit("input_height", c.input.height);
  visit("input_mode", c.input.resize);
  visit("input_mean", c.input.mean);
  visit("input_std", c.input.std_dev);
  visit("input_channel_order", c.input.order);
  visit("input_scale", c.input.quantization.scale);
  visit("input_zero_point", c.input.quantization.zero_point);
  visit("input_resample", c.input.resample);
  visit("augment_rotation_deg", c.augment_rotation_deg);
  visit("augment_pan_deg", c.augment_pan_deg);
  visit("augment_tilt_deg", c.augment_tilt_deg);
  visit("augment_fill", c.augment_fill);
  visit("augment_views", c.augment_views);
  visit("view_translation_m", c.view_translation_m);
  visit("view_rotation_deg", c.view_rotation_deg);
  visit("view_fixate", c.view_fixate);
  visit("intrinsics", c.intrinsics);
  visit("workers", c.workers);
  visit("sequence_stride", c.sequence_stride);
  visit("crop_train", c.crop_train);
  visit("val_fraction", c.val_fraction);
  visit("val_recordings", c.val_recordings);
  visit("early_stop_patience", c.early_stop_patience);
  visit("val_selection", c.val_selection);
  visit("refit", c.refit);
  visit("width_multiplier", c.width_multiplier);
  visit("head", c.head);
  visit("sequence_length", c.sequence_length);
  visit("fc_features", c.fc_features);
  visit("lstm_hidden", c.lstm_hidden);
  visit("dropout", c.dropout);
  visit("aux_heads", c.aux_heads);
  visit("aux_loss_weight", c.aux_loss_weight);
  visit("loss_all_steps", c.loss_all_steps);
  visit("loss", c.loss);
  visit("loss_norm", c.loss_norm);
  visit("beta", c.beta);
  visit("sx_init", c.sx_init);
  visit("sq_init", c.sq_init);
  visit("batch_size", c.batch_size);
  visit("epochs", c.epochs);
  visit("learning_rate", c.learning_rate);
  visit("adam_beta1", c.adam_beta1);
  visit("adam_beta2", c.adam_beta2);
  visit("adam_eps", c.adam_eps);
  visit("weight_decay", c.weight_decay);
  visit("lr_schedule", c.lr_schedule);
  visit("lr_warmup_steps", c.lr_warmup_steps);
  visit("lr_final_ratio", c.lr_final_ratio);
  visit("lr_step_epochs", c.lr_step_epochs);
  visit("lr_step_gamma", c.lr_step_gamma);
  visit("grad_clip_norm", c.grad_clip_norm);
  visit("seed", c.seed);
  visit("deterministic", c.deterministic);
  visit("channels_last", c.channels_last);
  visit("max_steps", c.max_steps);
  visit("stop_after_epoch", c.stop_after_epoch);
  visit("checkpoint_every_steps", c.checkpoint_every_steps);
  visit("eval_every_epochs", c.eval_every_epochs);
  visit("threads", c.threads);
  visit("device", c.device);
  visit("pretrained", c.pretrained);
  visit("pretrained_prototxt", c.pretrained_prototxt);
  visit("pretrained_crop_5x5", c.pretrained_crop_5x5);
  visit("pretrained_mean", c.pretrained_mean);
  visit("pretrained_std", c.pretrained_std);
  visit("pretrained_channel_order", c.pretrained_channel_order);
}

void Require(bool ok, const std::string& message) {
  if (!ok) throw std::invalid_argument("training config: " + message);
}

// The network's sizes (model/network_size.h) against their bounds, before anything is
// allocated: a width of 100 would otherwise allocate for tens of seconds and end in
// std::bad_alloc. The keys named are those the size grows with (the flag in brackets).
void RequireSizesWithinBounds(const TrainConfig& c) {
  const model::NetworkSize size = EstimateNetworkSize(c);
  const std::string network = "width_multiplier (--width) " + model::CountText(c.width_multiplier) + ", input " +
                              std::to_string(c.input.width) + " x " + std::to_string(c.input.height) +
                              " (input_width, input_height: --input-size, --input-width, --input-height)";
  Require(size.problem.empty(), network + ": " + size.problem);
  const std::string head = c.head == model::HeadKind::kLstm
                               ? "lstm_hidden (--lstm-hidden) " + std::to_string(c.lstm_hidden)
                               : "fc_features (--fc-features) " + std::to_string(c.fc_features);
  Require(size.parameters <= model::kMaxParameters,
          network + ", " + head + ": the network would have " + model::CountText(size.parameters) + " parameters (" +
              model::ByteText(4 * size.parameters) + " as float), more than the bound of " +
              model::CountText(model::kMaxParameters) + " (2^28; docs/reliability.md)");
  const double tensor_bound = double(Model::kMaxTensorElements);
  Require(size.largest_weight <= tensor_bound,
          network + ", " + head + ": weight tensor " + size.largest_weight_name + " would have " +
              model::CountText(size.largest_weight) + " elements, more than the " + model::CountText(tensor_bound) +
              " (2^28) a tensor of an exported model may have (Model::kMaxTensorElements)");
  Require(size.largest_activation <= tensor_bound,
          network + ": activation " + size.largest_activation_name + " would have " +
              model::CountText(size.largest_activation) + " elements per frame, more than the " +
              model::CountText(tensor_bound) +
              " (2^28) a tensor of an exported model may have (Model::kMaxTensorElements)");
  if (c.device != "cpu") return;  // a GPU's memory is libtorch's to report
  const double memory = double(::sysconf(_SC_PHYS_PAGES)) * double(::sysconf(_SC_PAGE_SIZE));
  const double needed = TrainingBytesEstimate(c, size);
  Require(memory <= 0 || needed <= memory, network + ", " + head + ", batch_size (--batch) " +
                                               std::to_string(c.batch_size) + ", sequence_length (--sequence-length) " +
                                               std::to_string(c.sequence_length) + ": training would need about " +
                                               model::ByteText(needed) + ", more than this machine's " +
                                               model::ByteText(memory) + " of memory");
}

}  // namespace

std::string ToString(LossKind kind) { return kind == LossKind::kLearnable ? "learnable" : "beta"; }
std::string ToString(LossNorm norm) { return norm == LossNorm::kL1 ? "l1" : "l2"; }

std::string ToString(LrSchedule schedule) {
  switch (schedule) {
    case LrSchedule::kConstant:
      return "constant";
    case LrSchedule::kCosine:
      return "cosine";
    case LrSchedule::kStep:
      return "step";
  }
  return "?";
}

std::string ToString(TrainCrop crop) {
  switch (crop) {
    case TrainCrop::kCentre:
      return "centre";
    case TrainCrop::kRandom:
      return "random";
  }
  return "?";
}

LrSchedule ParseLrSchedule(const std::string& name) {
  if (name == "constant") return LrSchedule::kConstant;
  if (name == "cosine") return LrSchedule::kCosine;
  if (name == "step") return LrSchedule::kStep;
  throw std::invalid_argument("unknown learning-rate schedule '" + name + "' (constant, cosine, step)");
}

TrainCrop ParseTrainCrop(const std::string& name) {
  if (name == "centre" || name == "center") return TrainCrop::kCentre;
  if (name == "random") return TrainCrop::kRandom;
  throw std::invalid_argument("unknown training crop '" + name + "' (centre, random)");
}

std::string ToString(ValSelection rule) {
  switch (rule) {
    case ValSelection::kLowest:
      return "lowest";
    case ValSelection::kWithinError:
      return "within-error";
  }
  return "?";
}

ValSelection ParseValSelection(const std::string& name) {
  if (name == "lowest") return ValSelection::kLowest;
  if (name == "within-error") return ValSelection::kWithinError;
  throw std::invalid_argument("unknown validation selection '" + name + "' (lowest, within-error)");
}

LossKind ParseLossKind(const std::string& name) {
  if (name == "learnable") return LossKind::kLearnable;
  if (name == "beta") return LossKind::kBeta;
  throw std::invalid_argument("unknown loss '" + name + "' (learnable, beta)");
}

LossNorm ParseLossNorm(const std::string& name) {
  if (name == "l1") return LossNorm::kL1;
  if (name == "l2") return LossNorm::kL2;
  throw std::invalid_argument("unknown loss norm '" + name + "' (l1, l2)");
}

json ToJson(const TrainConfig& config) {
  json j = json::object();
  VisitFields(config, [&](const char* key, const auto& value) { j[key] = Encode(value); });
  return j;
}

TrainConfig ApplyJson(const TrainConfig& base, const json& j, const std::string& source) {
  if (!j.is_object()) throw std::invalid_argument(source + ": a training config is a JSON object");
  TrainConfig config = base;
  std::set<std::string> known;
  VisitFields(config, [&](const char* key, auto& value) {
    known.insert(key);
    const auto it = j.find(key);
    if (it == j.end()) return;
    try {
      Decode(*it, &value);
    } catch (const std::exception& e) {
      throw std::invalid_argument(source + ": key '" + key + "': " + e.what());
    }
  });
  for (const auto& [key, value] : j.items()) {
    if (known.count(key) == 0) throw std::invalid_argument(source + ": unknown key '" + key + "'");
  }
  // The quantization follows a changed normalisation unless it is given too.
  const bool normalisation_changed =
      j.contains("input_mean") || j.contains("input_std") || j.contains("input_channel_order");
  if (normalisation_changed && !j.contains("input_scale") && !j.contains("input_zero_point")) {
    config.input.quantization =
        data::FitInputQuantization(config.input.mean, config.input.std_dev, config.input.Channels());
  }
  return config;
}

TrainConfig ApplyStoredJson(const json& j, const std::string& source) {
  TrainConfig before_the_key;
  before_the_key.input.resample = ResampleFilter::kBilinear;  // runs stored before input_resample existed
  before_the_key.channels_last = false;                       // ... before channels_last existed
  return ApplyJson(before_the_key, j, source);
}

void Validate(const TrainConfig& c) {
  Require(!c.data.empty(), "data: no dataset folder");
  Require(c.input.width >= 32 && c.input.height >= 32,
          "input_width / input_height: at least 32 (five stride-2 stages)");
  Require(c.input.quantization.scale > 0, "input_scale must be > 0");
  Require(c.input.quantization.zero_point >= -128 && c.input.quantization.zero_point <= 127,
          "input_zero_point must lie in [-128, 127]");
  Require(c.augment_rotation_deg >= 0 && c.augment_rotation_deg <= 180, "augment_rotation_deg must lie in [0, 180]");
  Require(c.augment_pan_deg >= 0 && c.augment_pan_deg <= 90 && c.augment_tilt_deg >= 0 && c.augment_tilt_deg <= 90,
          "augment_pan_deg and augment_tilt_deg must lie in [0, 90]");
  Require(c.augment_views >= 0, "augment_views must be >= 0");
  Require(c.augment_views == 0 || c.view_translation_m > 0 || c.view_rotation_deg > 0,
          "augment_views needs view_translation_m or view_rotation_deg above 0 (else the views are copies)");
  Require(!c.view_fixate || (c.augment_views > 0 && c.view_translation_m > 0),
          "view_fixate turns moved cameras: it needs augment_views and view_translation_m above 0");
  Require(c.view_translation_m >= 0 && c.view_translation_m <= 100, "view_translation_m must lie in [0, 100]");
  Require(c.view_rotation_deg >= 0 && c.view_rotation_deg <= 90, "view_rotation_deg must lie in [0, 90]");
  Require(c.intrinsics.empty() || (c.intrinsics.size() == 4 && c.intrinsics[0] > 0 && c.intrinsics[1] > 0 &&
                                   std::isfinite(c.intrinsics[2]) && std::isfinite(c.intrinsics[3])),
          "intrinsics: fx,fy,cx,cy (pixels, fx and fy > 0)");
  Require(c.workers >= 0 && c.workers <= kMaxWorkers, "workers must lie in [0, " + std::to_string(kMaxWorkers) +
                                                          "] (loader threads), not " + std::to_string(c.workers));
  Require(c.sequence_stride >= 1, "sequence_stride must be >= 1");
  Require(c.width_multiplier > 0 && c.width_multiplier <= model::kMaxWidthMultiplier,
          "width_multiplier (--width) must lie in (0, " + model::CountText(model::kMaxWidthMultiplier) + "], not " +
              model::CountText(c.width_multiplier));
  Require(c.sequence_length >= 1, "sequence_length must be >= 1");
  Require(c.sequence_length == 1 || c.head == model::HeadKind::kLstm,
          "sequence_length > 1 needs head 'lstm' (the fc head sees one frame)");
  Require(c.fc_features >= 1 && c.lstm_hidden >= 1, "fc_features and lstm_hidden must be >= 1");
  Require(c.dropout >= 0 && c.dropout < 1, "dropout must lie in [0, 1)");
  Require(c.aux_loss_weight >= 0, "aux_loss_weight must be >= 0");
  Require(c.beta > 0, "beta must be > 0");
  Require(c.batch_size >= 1, "batch_size must be >= 1");
  Require(c.epochs >= 1, "epochs must be >= 1");
  Require(c.learning_rate > 0, "learning_rate must be > 0");
  Require(c.adam_beta1 >= 0 && c.adam_beta1 < 1 && c.adam_beta2 >= 0 && c.adam_beta2 < 1,
          "adam_beta1 and adam_beta2 must lie in [0, 1)");
  Require(c.adam_eps > 0, "adam_eps must be > 0");
  Require(c.weight_decay >= 0, "weight_decay must be >= 0");
  Require(c.lr_warmup_steps >= 0, "lr_warmup_steps must be >= 0");
  Require(c.lr_final_ratio >= 0 && c.lr_final_ratio <= 1, "lr_final_ratio must lie in [0, 1]");
  Require(c.lr_step_epochs >= 1, "lr_step_epochs must be >= 1");
  Require(c.lr_step_gamma > 0 && c.lr_step_gamma <= 1, "lr_step_gamma must lie in (0, 1]");
  Require(c.grad_clip_norm >= 0, "grad_clip_norm must be >= 0 (0: no clipping)");
  Require(c.val_fraction >= 0 && c.val_fraction < 1, "val_fraction must lie in [0, 1)");
  Require(c.early_stop_patience >= 0, "early_stop_patience must be >= 0");
  const bool validation = c.val_fraction > 0 || !c.val_recordings.empty();
  Require(c.early_stop_patience == 0 || validation,
          "early_stop_patience needs a validation split (val_fraction or val_recordings)");
  Require(!c.refit || validation,
          "refit needs a validation split (val_fraction or val_recordings) to choose its epoch");
  Require(c.stop_after_epoch >= 0, "stop_after_epoch must be >= 0 (0: every epoch)");
  Require(!validation || c.eval_every_epochs > 0,
          "a validation split needs eval_every_epochs > 0 (it is evaluated then)");
  Require(c.max_steps >= 0 && c.checkpoint_every_steps >= 0 && c.eval_every_epochs >= 0,
          "max_steps, checkpoint_every_steps and eval_every_epochs must be >= 0");
  Require(c.threads >= 0, "threads must be >= 0 (0: every core)");
  Require(c.pretrained_mean.size() == c.pretrained_std.size() &&
              (c.pretrained_mean.empty() || c.pretrained_mean.size() == 3),
          "pretrained_mean and pretrained_std: three values each, or neither");
  for (float s : c.pretrained_std) Require(s > 0, "pretrained_std must be > 0");
  Require(
      c.pretrained_channel_order.empty() || c.pretrained_channel_order == "rgb" || c.pretrained_channel_order == "bgr",
      "pretrained_channel_order must be rgb or bgr");
  Require(c.device == "cpu" || c.device.rfind("cuda", 0) == 0, "device must be cpu, cuda or cuda:N");
  RequireSizesWithinBounds(c);
}

model::NetworkSize EstimateNetworkSize(const TrainConfig& c) {
  model::NetworkSize size = model::EstimateBackbone(model::GoogLeNetStages(c.width_multiplier), c.input.Channels(),
                                                    c.input.height, c.input.width);
  const double features = model::GoogLeNetFeatureChannels(c.width_multiplier);
  if (c.head == model::HeadKind::kLstm) {
    model::AddLstmHead(features, c.lstm_hidden, &size);
  } else {
    model::AddFcHead(features, c.fc_features, &size);
  }
  return size;
}

double TrainingBytesEstimate(const TrainConfig& c, const model::NetworkSize& size) {
  // Weights, gradients and Adam's two moments; per frame of a batch, what the backward pass
  // keeps and the loader's copy of the input.
  const double input = double(c.input.Channels()) * c.input.width * c.input.height;
  return 4 * (4 * size.parameters + double(c.batch_size) * c.sequence_length * (size.training_values + input));
}

}  // namespace kestrel::train
