// Text files as the loaders and imports read them: lines without their line ends (LF or CRLF),
// and a line's white-space separated tokens.
#ifndef KESTREL_TRAINER_DATA_TEXT_FILE_H_
#define KESTREL_TRAINER_DATA_TEXT_FILE_H_

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace kestrel::data {

// Throws std::runtime_error "FILE: cannot open file" / "FILE: read error".
std::string ReadText(const std::filesystem::path& file);
// SplitLines(ReadText(file)).
std::vector<std::string> ReadLines(const std::filesystem::path& file);
// The lines of a file's bytes: split at LF, one CR before it dropped; no line after a final LF.
std::vector<std::string> SplitLines(std::string_view text);
std::vector<std::string> Tokens(const std::string& line);

}  // namespace kestrel::data

#endif  // KESTREL_TRAINER_DATA_TEXT_FILE_H_
