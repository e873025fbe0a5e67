#include "trainer/import/bad_rows.h"

#include <charconv>
#include <cmath>
#include <map>

namespace kestrel::import {
namespace {

constexpr size_t kMaxListedRows = 100;

}  // namespace

std::string LineOf(const std::filesystem::path& file, int line) {
  return file.string() + (line > 0 ? ":" + std::to_string(line) : "");
}

std::string ByteOf(const std::filesystem::path& file, uint64_t offset) {
  return file.string() + ": byte " + std::to_string(offset);
}

std::string AtLine(const std::filesystem::path& file, int line, const std::string& what) {
  return LineOf(file, line) + ": " + what;
}

std::string AtByte(const std::filesystem::path& file, uint64_t offset, const std::string& what) {
  return ByteOf(file, offset) + ": " + what;
}

double ParseRowNumber(const std::string& token, const std::filesystem::path& file, int line, const std::string& field) {
  double value = 0;
  const char* end = token.data() + token.size();
  const auto [stop, error] = std::from_chars(token.data() + (token.size() > 1 && token[0] == '+'), end, value);
  if (error != std::errc() || stop != end || !std::isfinite(value)) {
    throw RowError(data::BadItemKind::kBadLabel,
                   AtLine(file, line, field + ": '" + token + "' is not a finite number"));
  }
  return value;
}

void BadRows::Check(const std::string& what, bool skip_bad) const {
  if (items_.empty() || skip_bad) return;
  std::string message = what + ": " + std::to_string(items_.size()) + " bad row" + (items_.size() == 1 ? "" : "s") +
                        " (--skip-bad leaves them out and imports the rest):";
  for (size_t i = 0; i < items_.size() && i < kMaxListedRows; ++i) message += "\n  " + items_[i].message;
  if (items_.size() > kMaxListedRows)
    message += "\n  ... and " + std::to_string(items_.size() - kMaxListedRows) + " more";
  throw std::runtime_error(message);
}

std::string BadRows::Report() const {
  if (items_.empty()) return "";
  std::map<data::BadItemKind, int> counts;
  for (const data::BadItem& item : items_) ++counts[item.kind];
  std::string report = "left out " + std::to_string(items_.size()) + " bad row" + (items_.size() == 1 ? "" : "s") + ":";
  const char* separator = " ";
  for (const auto& [kind, count] : counts) {
    report += separator + std::to_string(count) + " " + data::ToString(kind) + (count > 1 ? "s" : "");
    separator = ", ";
  }
  for (const data::BadItem& item : items_) report += "\n  " + data::ToString(item.kind) + ": " + item.message;
  return report;
}

}  // namespace kestrel::import
