#pragma once
// The learned policy as a TorchScript file, behind the torch-free Policy interface.
//
// File layout (written by `atrs export` / export_checkpoint): a TorchScript module whose
// forward(obs: Tensor[B, obs_dim] float32) -> Tensor[B, 4] in [-1, 1] is the actor (columns gate,
// ratio, bias, inflation), with the extra file "atrs_policy.json":
//   {"format": "atrs-policy/1", "obs_dim": 16, "act_dim": 4,
//    "observation": ["log10_eps", ...], "action": ["gate", "ratio", "bias", "inflation"],
//    "hidden": 256, "source": "<checkpoint>",
//    "training_env": {...},   (atrs export: the EnvSettings of the training run, solver included;
//                              optional)
//    "deployment": {"min_time_tightness": 0.85}}   (atrs export --min-time-tightness: the gate
//                              the policy is to run behind, EnvSettings::min_time_tightness; optional)
// obs_dim is kObsDim (16, the extended observation) or kPaperObsDim (11: a policy over the paper's
// features only, which reads the first 11 entries of every Observation). Loading refuses a file
// without that record or with another format, dimension or layout.
// Python: torch.jit.load(path, _extra_files={"atrs_policy.json": ""}) loads the same file.

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "atrs/rl/policy.hpp"

namespace atrs::rl {

/// Names of the kObsDim observation features and 4 action components, in order (the layout record).
const std::vector<std::string>& observation_layout();
const std::vector<std::string>& action_layout();

/// Threads of LibTorch's intra-op pool and of OpenBLAS (when it is the BLAS) for the calling
/// thread's network work. One is fastest for the batch sizes of inference and of a 512-batch TD3
/// update on the 2-core machine (atrs_bench_td3, atrs_bench_inference).
void set_network_threads(int n);

/// How TorchScriptPolicy::act evaluates the network.
///  - direct (default): the file's weights through BLAS, without LibTorch's dispatcher (20-50 us
///    less per decision step at N <= 100 segments; docs/BENCHMARKS.md, "Batched actor
///    inference"). Same outputs to ~1e-6, not bit for bit. Taken only
///    when the file has exactly the parameters of atrs export's actor and reproduces its
///    forward() on a probe batch within 1e-5; otherwise as torchscript.
///  - torchscript: the file's forward().
enum class PolicyEvaluation { direct, torchscript };

class TorchScriptPolicy final : public Policy {
 public:
  /// Throws std::invalid_argument naming the file and the problem (unreadable, not TorchScript,
  /// missing or mismatched layout record, wrong output shape on a probe input).
  explicit TorchScriptPolicy(const std::string& path, PolicyEvaluation how = PolicyEvaluation::direct);
  ~TorchScriptPolicy() override;
  TorchScriptPolicy(TorchScriptPolicy&&) noexcept;
  TorchScriptPolicy& operator=(TorchScriptPolicy&&) noexcept;

  /// One batched forward pass over all observations (no autograd).
  std::vector<Action> act(const std::vector<Observation>& obs) override;

  /// The layout record (JSON text) stored with the policy.
  const std::string& metadata() const;
  /// The solver settings of the training run, from the record's "training_env" (atrs export);
  /// nullopt for files exported before they were recorded.
  std::optional<CadmmSettings> training_solver() const;
  /// The time-tightness gate the file asks for (EnvSettings::min_time_tightness): the record's
  /// "deployment.min_time_tightness" (atrs export --min-time-tightness), else its training run's
  /// "training_env.min_time_tightness"; nullopt when neither is recorded. Throws
  /// std::invalid_argument naming the file when the value is not a number in [0, 4].
  std::optional<double> min_time_tightness() const;
  /// Whether act() takes the direct path (PolicyEvaluation).
  bool direct() const;
  /// Total time spent in act() so far (s) and the number of calls.
  double inference_time() const;
  long calls() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace atrs::rl
