#include "atrs/rl/policy_factory.hpp"

#include <stdexcept>

namespace atrs::rl {

bool is_policy_file(const std::string& name) {
  return name.find('/') != std::string::npos || (name.size() > 3 && name.compare(name.size() - 3, 3, ".pt") == 0);
}

std::unique_ptr<Policy> make_policy(const std::string& name, const PolicyOptions& options, const std::string& field) {
  if (std::unique_ptr<Policy> builtin = make_builtin_policy(name, options.rule)) return builtin;
  if (!is_policy_file(name))
    throw std::invalid_argument(field + ": unknown method '" + name + "', expected " + builtin_policy_names() +
                                " or a TorchScript policy file (a path ending in .pt or containing '/')");
  return std::make_unique<TorchScriptPolicy>(name, options.evaluation);
}

}  // namespace atrs::rl
