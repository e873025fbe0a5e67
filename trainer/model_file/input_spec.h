// The model file's InputSpec for a training run's input configuration: size, colour order,
// resize mode and the folded normalisation (data::MakeInputTransform is the one fold; this only
// copies its result and the mean/std it came from into the schema's table).
#ifndef KESTREL_TRAINER_MODEL_FILE_INPUT_SPEC_H_
#define KESTREL_TRAINER_MODEL_FILE_INPUT_SPEC_H_

#include "kestrel/schema/kestrel_model_generated.h"
#include "trainer/data/input_config.h"

namespace kestrel::model_file {

fb::InputSpecT MakeInputSpec(const data::InputConfig& input);

}  // namespace kestrel::model_file

#endif  // KESTREL_TRAINER_MODEL_FILE_INPUT_SPEC_H_
