// The rows of an import's input files that cannot be used (a line that does not parse, a pose
// that is not valid, an image that is not there). An import finds them all before it stops, and
// names each by file and line ("file:line: what"; binary files: "file: byte N: what"), as the
// dataset loaders do (trainer/data/dataset.h); with skip_bad it leaves them out and lists them.
#ifndef KESTREL_TRAINER_IMPORT_BAD_ROWS_H_
#define KESTREL_TRAINER_IMPORT_BAD_ROWS_H_

#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "trainer/data/dataset.h"

namespace kestrel::import {

// "file:line" (line > 0), else "file"; "file: byte N".
std::string LineOf(const std::filesystem::path& file, int line);
std::string ByteOf(const std::filesystem::path& file, uint64_t offset);
// The same, then ": what".
std::string AtLine(const std::filesystem::path& file, int line, const std::string& what);
std::string AtByte(const std::filesystem::path& file, uint64_t offset, const std::string& what);

// One row is unusable; the message names where.
class RowError : public std::runtime_error {
 public:
  RowError(data::BadItemKind kind, const std::string& message) : std::runtime_error(message), kind_(kind) {}
  data::BadItemKind kind() const { return kind_; }

 private:
  data::BadItemKind kind_;
};

// A finite number, the whole token; throws RowError naming the file, line and field.
double ParseRowNumber(const std::string& token, const std::filesystem::path& file, int line, const std::string& field);

class BadRows {
 public:
  void Add(const RowError& error) { items_.push_back(data::BadItem{error.kind(), error.what(), "", -1}); }
  void Add(data::BadItemKind kind, const std::string& message) {
    items_.push_back(data::BadItem{kind, message, "", -1});
  }
  const std::vector<data::BadItem>& items() const { return items_; }

  // Without skip_bad, any bad row is an error that names each (at most 100, then a count);
  // `what` says what was being read ("COLMAP model M").
  void Check(const std::string& what, bool skip_bad) const;
  // "left out 3 bad rows: 2 bad labels, 1 missing image", then one line per row; "" for none.
  std::string Report() const;

 private:
  std::vector<data::BadItem> items_;
};

}  // namespace kestrel::import

#endif  // KESTREL_TRAINER_IMPORT_BAD_ROWS_H_
