#pragma once
// One place that turns a policy name into a Policy: the built-in policies (policy.hpp) and
// TorchScript policy files (torchscript_policy.hpp). Torch-free header; defined in atrs_rl.

#include <memory>
#include <string>

#include "atrs/rl/policy.hpp"
#include "atrs/rl/torchscript_policy.hpp"

namespace atrs::rl {

struct PolicyOptions {
  RuleSettings rule;                                        ///< for "rule"
  PolicyEvaluation evaluation = PolicyEvaluation::direct;  ///< for a policy file
};

/// Whether `name` is read as a policy file: it contains '/' or ends in ".pt".
bool is_policy_file(const std::string& name);

/// A built-in policy (make_builtin_policy, with options.rule) or a policy file (TorchScriptPolicy). Another name throws std::invalid_argument
/// "<field>: unknown method '<name>', expected ..." before anything is read as a file; a file that
/// does not load throws TorchScriptPolicy's error.
std::unique_ptr<Policy> make_policy(const std::string& name, const PolicyOptions& options = {},
                                    const std::string& field = "policy");

}  // namespace atrs::rl
