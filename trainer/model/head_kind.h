// Which head turns the backbone's pooled features into a pose (torch-free, so configurations
// and tools can name it without libtorch).
#ifndef KESTREL_TRAINER_MODEL_HEAD_KIND_H_
#define KESTREL_TRAINER_MODEL_HEAD_KIND_H_

#include <string>

namespace kestrel::model {

// kFc: PoseNet's FC 2048 -> ReLU -> dropout -> xyz / quaternion, one frame at a time.
// kLstm: the paper's two parallel LSTM cells (position, orientation) over a window of frames.
enum class HeadKind { kFc, kLstm };

std::string ToString(HeadKind head);              // "fc", "lstm"
HeadKind ParseHeadKind(const std::string& name);  // throws std::invalid_argument for other names

}  // namespace kestrel::model

#endif  // KESTREL_TRAINER_MODEL_HEAD_KIND_H_
