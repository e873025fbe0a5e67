// Which operator kinds and pool kinds of the schema a model holds, for the completeness tests
// (docs/adding-an-operator.md): a kind the schema has and a model that should hold every kind
// lacks is a part that was never added.
#ifndef KESTREL_TESTS_SUPPORT_OPERATOR_KINDS_H_
#define KESTREL_TESTS_SUPPORT_OPERATOR_KINDS_H_

#include <set>
#include <string>
#include <vector>

#include "kestrel/schema/kestrel_model_generated.h"

namespace kestrel::test_support {

// The names of the schema's operator kinds ("Conv2DOptions") and pool kinds ("pool MAXIMUM")
// that no operator of `model` has.
inline std::vector<std::string> MissingOperatorKinds(const fb::Model& model) {
  std::set<fb::OperatorOptions> kinds;
  std::set<fb::PoolKind> pools;
  for (const auto* list : {model.backbone(), model.head_recurrent(), model.head_readout()}) {
    if (list == nullptr) continue;
    for (const fb::Operator* op : *list) {
      kinds.insert(op->options_type());
      if (const fb::Pool2DOptions* pool = op->options_as_Pool2DOptions()) pools.insert(pool->kind());
    }
  }
  std::vector<std::string> missing;
  for (const fb::OperatorOptions kind : fb::EnumValuesOperatorOptions()) {
    if (kind != fb::OperatorOptions::NONE && kinds.count(kind) == 0)
      missing.push_back(fb::EnumNameOperatorOptions(kind));
  }
  for (const fb::PoolKind pool : fb::EnumValuesPoolKind()) {
    if (pools.count(pool) == 0) missing.push_back(std::string("pool ") + fb::EnumNamePoolKind(pool));
  }
  return missing;
}

}  // namespace kestrel::test_support

#endif  // KESTREL_TESTS_SUPPORT_OPERATOR_KINDS_H_
