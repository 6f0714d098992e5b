// TorchScript export of the actor and the TorchScript policy. The C++ frontend cannot script a
// module, so the actor is rebuilt as a torch::jit::Module: its weights registered as parameters
// and forward() written in TorchScript with define() (checked with Debian's LibTorch 1.13).
#include <dlfcn.h>
#include <torch/script.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <iterator>
#include <map>

#include <nlohmann/json.hpp>

#include "atrs/rl/networks.hpp"
#include "atrs/rl/torchscript_policy.hpp"
#include "atrs/solver/json_io.hpp"
#include "direct_actor.hpp"

namespace atrs::rl {

namespace {

constexpr const char* kPolicyFormat = "atrs-policy/1";
constexpr const char* kMetaFile = "atrs_policy.json";

std::string name_of(const std::string& dotted) {
  std::string s = dotted;
  for (char& c : s)
    if (c == '.') c = '_';
  return s;
}

}  // namespace

void set_network_threads(int n) {
  torch::set_num_threads(std::max(1, n));
  // OpenBLAS (Debian's libblas alternative) runs its own pool inside every GEMM; looked up at run
  // time so that another BLAS simply skips the call.
  using Fn = void (*)(int);
  if (auto fn = reinterpret_cast<Fn>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))) fn(std::max(1, n));
}

const std::vector<std::string>& observation_layout() {
  static const std::vector<std::string> v = {"log10_eps",       "log10_dual_norm", "log10_energy_density",
                                             "tanh_eps_slope",  "duration",        "tanh_log_eps_right_minus_left",
                                             "log10_max_eps",   "log10_max_dual_norm", "max_log10_energy_density",
                                             "log10_mean_eps",  "segments_over_n_max",
                                             "mean_speed_over_limit", "peak_speed_over_limit",
                                             "max_mean_speed_over_limit", "max_peak_speed_over_limit",
                                             "time_tightness"};
  return v;
}

const std::vector<std::string>& action_layout() {
  static const std::vector<std::string> v = {"gate", "ratio", "bias", "inflation"};
  return v;
}

void save_actor_torchscript(Actor& actor, const std::string& path, const std::string& source,
                            const std::string& training_env, std::optional<double> min_time_tightness) {
  torch::NoGradGuard ng;
  torch::jit::Module m("AtrsPolicy");
  const int in = actor->obs_dim;  // the file reads the first `in` observation entries
  for (const auto& p : actor->named_parameters()) m.register_parameter(name_of(p.key()), p.value().detach().clone(), false);
  const auto hidden = actor->gate->weight.size(1);
  const std::string h = std::to_string(hidden);
  m.define(R"(
def forward(self, obs: Tensor) -> Tensor:
    x = torch.linear(obs, self.encoder_0_weight, self.encoder_0_bias)
    x = torch.relu(torch.layer_norm(x, [)" + h + R"(], self.encoder_1_weight, self.encoder_1_bias, 1e-05, False))
    x = torch.linear(x, self.encoder_3_weight, self.encoder_3_bias)
    x = torch.relu(torch.layer_norm(x, [)" + h + R"(], self.encoder_4_weight, self.encoder_4_bias, 1e-05, False))
    g = torch.linear(x, self.gate_weight, self.gate_bias)
    r = torch.linear(x, self.ratio_weight, self.ratio_bias)
    b = torch.linear(x, self.bias_weight, self.bias_bias)
    i = torch.linear(x, self.inflation_weight, self.inflation_bias)
    return torch.tanh(torch.cat([g, r, b, i], 1))
)");
  const std::vector<std::string> layout(observation_layout().begin(), observation_layout().begin() + in);
  nlohmann::json meta = {{"format", kPolicyFormat},          {"obs_dim", in},
                         {"act_dim", kActDim},               {"observation", layout},
                         {"action", action_layout()},        {"hidden", hidden},
                         {"source", source}};
  if (!training_env.empty()) meta["training_env"] = nlohmann::json::parse(training_env);
  if (min_time_tightness) meta["deployment"] = {{"min_time_tightness", *min_time_tightness}};
  torch::jit::ExtraFilesMap extra{{kMetaFile, meta.dump(2)}};
  write_file_atomically(path, [&](const std::string& tmp) { m.save(tmp, extra); });
}

struct TorchScriptPolicy::Impl {
  torch::jit::Module module;
  std::string meta;
  std::string path;
  std::optional<detail::DirectActor> direct;  // set when the file's forward() is atrs export's
  std::vector<float> x, y, scratch;  // the direct path's buffers
  double time = 0;
  long calls = 0;
  int in = kObsDim;  // observation entries the file's actor reads (the first ones)
};

namespace {

// The actor's weights from the module's parameters, if it has exactly those of atrs export's
// actor; nullopt otherwise (another architecture: act() then calls forward()).
std::optional<detail::DirectActor> direct_from(const torch::jit::Module& module) {
  std::map<std::string, torch::Tensor> p;
  for (const auto& np : module.named_parameters(/*recurse=*/false)) p[np.name] = np.value.detach().to(torch::kFloat32).contiguous();
  const char* names[] = {"encoder_0_weight", "encoder_0_bias", "encoder_1_weight", "encoder_1_bias", "encoder_3_weight",
                         "encoder_3_bias",   "encoder_4_weight", "encoder_4_bias", "gate_weight",     "gate_bias",
                         "ratio_weight",     "ratio_bias",       "bias_weight",    "bias_bias",       "inflation_weight",
                         "inflation_bias"};
  if (p.size() != std::size(names)) return std::nullopt;
  for (const char* n : names)
    if (!p.count(n)) return std::nullopt;
  const auto values = [&](const char* n) {
    const torch::Tensor& t = p.at(n);
    return std::vector<float>(t.data_ptr<float>(), t.data_ptr<float>() + t.numel());
  };
  const torch::Tensor& w0 = p.at("encoder_0_weight");
  if (w0.dim() != 2) return std::nullopt;
  detail::DirectActor a;
  a.hidden = static_cast<int>(w0.size(0));
  a.in = static_cast<int>(w0.size(1));
  a.out = kActDim;
  a.w0 = values("encoder_0_weight"), a.b0 = values("encoder_0_bias");
  a.g1 = values("encoder_1_weight"), a.o1 = values("encoder_1_bias");
  a.w3 = values("encoder_3_weight"), a.b3 = values("encoder_3_bias");
  a.g4 = values("encoder_4_weight"), a.o4 = values("encoder_4_bias");
  for (const char* head : {"gate", "ratio", "bias", "inflation"}) {
    const std::vector<float> w = values((std::string(head) + "_weight").c_str()), b = values((std::string(head) + "_bias").c_str());
    a.wh.insert(a.wh.end(), w.begin(), w.end());
    a.bh.insert(a.bh.end(), b.begin(), b.end());
  }
  if (!a.consistent()) return std::nullopt;
  return a;
}

}  // namespace

TorchScriptPolicy::TorchScriptPolicy(const std::string& path, PolicyEvaluation how) : impl_(std::make_unique<Impl>()) {
  auto fail = [&](const std::string& why) { throw std::invalid_argument("policy " + path + ": " + why); };
  if (!std::filesystem::is_regular_file(path)) fail("no such file");
  impl_->path = path;
  torch::jit::ExtraFilesMap extra{{kMetaFile, ""}};
  try {
    impl_->module = torch::jit::load(path, c10::nullopt, extra);
  } catch (const c10::Error& e) {
    fail("not a readable TorchScript file (" + std::string(e.what_without_backtrace()).substr(0, 160) + ")");
  }
  impl_->meta = extra[kMetaFile];
  if (impl_->meta.empty()) fail("no " + std::string(kMetaFile) + " layout record (not exported by atrs export?)");
  nlohmann::json meta;
  try {
    meta = nlohmann::json::parse(impl_->meta);
  } catch (const nlohmann::json::exception&) {
    fail(std::string(kMetaFile) + " is not valid JSON");
  }
  auto field = [&](const char* key) -> const nlohmann::json& {
    if (!meta.is_object() || !meta.contains(key)) fail(std::string(kMetaFile) + ": missing field '" + key + "'");
    return meta[key];
  };
  if (field("format") != kPolicyFormat) fail("field 'format' is not " + std::string(kPolicyFormat));
  // A policy reads the first obs_dim entries of the current layout: the paper's 11 (files exported
  // before the extended observation) or all of them.
  if (field("obs_dim") != kObsDim && field("obs_dim") != kPaperObsDim)
    fail("field 'obs_dim' is " + field("obs_dim").dump() + ", expected " + std::to_string(kPaperObsDim) + " or " +
         std::to_string(kObsDim));
  const int in = field("obs_dim").get<int>();
  impl_->in = in;
  if (field("act_dim") != kActDim) fail("field 'act_dim' is " + field("act_dim").dump() + ", expected " + std::to_string(kActDim));
  const std::vector<std::string> layout(observation_layout().begin(), observation_layout().begin() + in);
  if (field("observation") != nlohmann::json(layout))
    fail("field 'observation': the policy was trained on a different observation layout");
  if (field("action") != nlohmann::json(action_layout())) fail("field 'action': different action layout");
  impl_->module.eval();
  try {
    torch::InferenceMode guard;
    const torch::Tensor out = impl_->module.forward({torch::zeros({2, in})}).toTensor();
    if (out.dim() != 2 || out.size(0) != 2 || out.size(1) != kActDim)
      fail("forward() does not map (B, " + std::to_string(in) + ") to (B, 4)");
  } catch (const c10::Error& e) {
    fail("forward() fails on a probe input (" + std::string(e.what_without_backtrace()).substr(0, 160) + ")");
  }
  if (how == PolicyEvaluation::direct) {
    // The direct path is taken only if it reproduces forward() on a probe batch (to float
    // round-off: BLAS and the layer norm sum in another order).
    std::optional<detail::DirectActor> d = direct_from(impl_->module);
    if (d && d->in == in) {
      torch::InferenceMode guard;
      const torch::Tensor probe = torch::linspace(-6.0, 6.0, 64 * in).reshape({64, in}).sin() * 4.0;
      const torch::Tensor ref = impl_->module.forward({probe}).toTensor().contiguous();
      std::vector<float> y(64 * kActDim);
      d->forward(64, probe.data_ptr<float>(), y.data(), impl_->scratch);
      bool same = true;  // written so that a NaN on either side counts as a difference
      for (std::size_t i = 0; i < y.size(); ++i) same = same && std::abs(y[i] - ref.data_ptr<float>()[i]) <= 1e-5f;
      if (same) impl_->direct = std::move(d);
    }
  }
}

TorchScriptPolicy::~TorchScriptPolicy() = default;
TorchScriptPolicy::TorchScriptPolicy(TorchScriptPolicy&&) noexcept = default;
TorchScriptPolicy& TorchScriptPolicy::operator=(TorchScriptPolicy&&) noexcept = default;

std::vector<Action> TorchScriptPolicy::act(const std::vector<Observation>& obs) {
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<Action> out(obs.size());
  if (!obs.empty() && impl_->direct) {
    impl_->x.resize(obs.size() * static_cast<std::size_t>(impl_->in));
    float* p = impl_->x.data();
    for (const Observation& o : obs) p = std::copy_n(o.begin(), impl_->in, p);
    impl_->y.resize(obs.size() * kActDim);
    impl_->direct->forward(static_cast<int>(obs.size()), impl_->x.data(), impl_->y.data(), impl_->scratch);
    for (std::size_t i = 0; i < obs.size(); ++i) std::copy_n(impl_->y.data() + i * kActDim, kActDim, out[i].begin());
  } else if (!obs.empty()) {
    torch::InferenceMode guard;
    torch::Tensor x = torch::empty({static_cast<std::int64_t>(obs.size()), impl_->in});
    float* p = x.data_ptr<float>();
    for (const Observation& o : obs) p = std::copy_n(o.begin(), impl_->in, p);
    const torch::Tensor y = impl_->module.forward({x}).toTensor().contiguous();
    const float* q = y.data_ptr<float>();
    for (std::size_t i = 0; i < obs.size(); ++i) std::copy_n(q + i * kActDim, kActDim, out[i].begin());
  }
  impl_->time += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ++impl_->calls;
  return out;
}

const std::string& TorchScriptPolicy::metadata() const { return impl_->meta; }

std::optional<CadmmSettings> TorchScriptPolicy::training_solver() const {
  const nlohmann::json meta = nlohmann::json::parse(impl_->meta);
  if (!meta.contains("training_env") || !meta["training_env"].contains("solver")) return std::nullopt;
  return settings_from_json(meta["training_env"]["solver"].dump());
}
std::optional<double> TorchScriptPolicy::min_time_tightness() const {
  const nlohmann::json meta = nlohmann::json::parse(impl_->meta);
  for (const char* section : {"deployment", "training_env"}) {
    if (!meta.contains(section) || !meta[section].contains("min_time_tightness")) continue;
    const nlohmann::json& v = meta[section]["min_time_tightness"];
    if (!v.is_number() || !(v.get<double>() >= 0 && v.get<double>() <= 4))
      throw std::invalid_argument("policy " + impl_->path + ": " + section +
                                  ".min_time_tightness must be a number in [0, 4]");
    return v.get<double>();
  }
  return std::nullopt;
}
bool TorchScriptPolicy::direct() const { return impl_->direct.has_value(); }
double TorchScriptPolicy::inference_time() const { return impl_->time; }
long TorchScriptPolicy::calls() const { return impl_->calls; }

}  // namespace atrs::rl
