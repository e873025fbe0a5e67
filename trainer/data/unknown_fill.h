// What the pixels of a new view that the original view never saw become (data/view_synthesis.h).
#ifndef KESTREL_TRAINER_DATA_UNKNOWN_FILL_H_
#define KESTREL_TRAINER_DATA_UNKNOWN_FILL_H_

#include <cstdint>
#include <string>

namespace kestrel::data {

// Black (as the roll augmentation's corners have always been), the nearest known pixel (a turn:
// the image's border repeated; a move: holes filled inwards from their edges), or the image's
// mean colour.
enum class UnknownFill : uint8_t { kBlack, kBorder, kMean };
std::string ToString(UnknownFill fill);                 // "black", "border", "mean"
UnknownFill ParseUnknownFill(const std::string& name);  // throws std::invalid_argument for others

}  // namespace kestrel::data

#endif  // KESTREL_TRAINER_DATA_UNKNOWN_FILL_H_
