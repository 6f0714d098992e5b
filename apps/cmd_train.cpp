// atrs train / atrs export: TD3 training of the shared re-splitting policy and its TorchScript
// export. The trainer's interface is torch-free; LibTorch stays inside atrs_rl.
#include <atomic>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "atrs/dist/comm.hpp"
#include "atrs/rl/trainer.hpp"
#include "atrs/solver/json_io.hpp"
#include "commands.hpp"
#include "progress.hpp"

namespace atrs::apps {

namespace {

std::atomic<bool> g_stop{false};
extern "C" void on_train_sigint(int) { g_stop.store(true); }

struct TrainOptions {
  std::string config;
  std::vector<std::string> problems;
  std::vector<std::string> validation;
  std::string out;
  int episodes = 0;
  long long seed = -1;
  bool resume = false;
  int threads = 0;
};

std::string hms(double s) {
  char buf[32];
  const long t = static_cast<long>(s + 0.5);
  std::snprintf(buf, sizeof buf, "%ld:%02ld:%02ld", t / 3600, (t / 60) % 60, t % 60);
  return buf;
}

}  // namespace

Command register_train(CLI::App& app) {
  auto o = std::make_shared<TrainOptions>();
  app.add_option("-c,--config", o->config, "Training settings JSON (configs/train.json; default: built-in)")
      ->check(CLI::ExistingFile);
  app.add_option("-p,--problems", o->problems, "Training problem set(s) (atrs-problems/1 JSON)")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--validation", o->validation,
                 "Validation problem set(s), never trained on: at every checkpoint the greedy actor runs them against "
                 "the fixed structure (OUT/validation.csv), and OUT/best.pt keeps the checkpoint of the lowest ratio")
      ->check(CLI::ExistingFile);
  app.add_option("-o,--out", o->out, "Output directory (log.csv, checkpoint.pt, k_base.csv)")->required();
  app.add_option("-n,--episodes", o->episodes, "Episodes (overrides the config)")->check(CLI::Range(1, 10000000));
  app.add_option("-s,--seed", o->seed, "Seed (overrides the config)")->check(CLI::NonNegativeNumber);
  app.add_flag("--resume", o->resume, "Continue from OUT/checkpoint.pt");
  app.add_option("-t,--threads", o->threads, "Threads for environments and networks (0 = all cores)")
      ->check(CLI::Range(0, 256));
  return [o]() {
    rl::TrainSettings st = o->config.empty() ? rl::TrainSettings{} : rl::load_train_settings(o->config);
    // Under mpirun rank 0 learns and writes; the other ranks step environments and stay quiet.
    const bool talk = dist::Comm::world().rank() == 0;
    if (talk) check_writable_directory(o->out, "--out");  // before any work (train() checks again)
    if (o->episodes > 0) st.episodes = o->episodes;
    if (o->seed >= 0) st.seed = static_cast<std::uint64_t>(o->seed);
    std::vector<Problem> problems;
    for (const auto& f : o->problems) {
      auto set = load_problem_set(f);
      problems.insert(problems.end(), set.begin(), set.end());
    }
    rl::TrainOptions opt;
    for (const auto& f : o->validation) {
      auto set = load_problem_set(f);
      opt.validation.insert(opt.validation.end(), set.begin(), set.end());
    }
    opt.out_dir = o->out;
    opt.resume = o->resume;
    opt.threads = o->threads;
    opt.interrupt = &g_stop;
    if (talk) opt.on_message = [](const std::string& m) { std::fprintf(stderr, "\ntrain: %s\n", m.c_str()); };
    if (talk) opt.progress = [](const rl::TrainProgress& p) {
      std::fprintf(stderr,
                   "train: %6d/%d episodes  success %5.1f%%  iterations %7.1f (fixed %7.1f, ratio %.3f)  reward %8.3f  "
                   "elapsed %s  eta %s\n",
                   p.episodes, p.total, 100.0 * p.success_rate, p.iterations_mean, p.k_base_mean,
                   p.k_base_mean > 0 ? p.iterations_mean / p.k_base_mean : 0.0, p.reward_mean, hms(p.elapsed).c_str(),
                   hms(p.eta).c_str());
    };
    if (talk)
      std::fprintf(stderr, "train: %zu problems, %d episodes, seed %llu%s%s\n", problems.size(), st.episodes,
                   static_cast<unsigned long long>(st.seed), o->resume ? ", resuming" : "",
                   dist::Comm::world().distributed()
                       ? (", " + std::to_string(dist::Comm::world().size()) + " ranks (1 learner)").c_str()
                       : "");
    g_stop.store(false);
    StopSignals stop_signals(on_train_sigint);
    const rl::TrainSummary s = rl::train(st, problems, opt);
    stop_signals.restore();
    if (!talk) return 0;
    std::fprintf(stderr,
                 "train: %s after %d episodes in %.1f s (baseline %.1f s, rollouts %.1f s for %lld decision steps, "
                 "networks %.1f s, %lld updates); checkpoint %s\n",
                 s.interrupted ? "interrupted" : "done", s.episodes, s.wall_time, s.baseline_time, s.rollout_time,
                 static_cast<long long>(s.decision_steps), s.network_time, static_cast<long long>(s.updates),
                 s.checkpoint.c_str());
    if (s.validation_best > 0)
      std::fprintf(stderr, "train: validation %.1f s; best %.4f of the fixed structure's iterations at %d episodes: %s\n",
                   s.validation_time, s.validation_best, s.validation_best_episodes,
                   (std::filesystem::path(o->out) / "best.pt").string().c_str());
    return s.interrupted ? 130 : 0;
  };
}

Command register_export(CLI::App& app) {
  auto ckpt = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  app.add_option("--checkpoint", *ckpt, "Training checkpoint (DIR/checkpoint.pt of atrs train)")->required();
  app.add_option("-o,--out", *out, "TorchScript policy file to write")->required();
  auto gate = std::make_shared<double>(-1.0);
  app.add_option("--min-time-tightness", *gate,
                 "Record a deployment gate: no split while the chain's time tightness is below this, in [0, 4] "
                 "(the planner and atrs evaluate apply it; default: none)")
      ->check(CLI::Range(0.0, 4.0));
  return [ckpt, out, gate]() {
    check_writable_file(*out, "--out");
    rl::export_checkpoint(*ckpt, *out, *gate >= 0 ? std::optional<double>(*gate) : std::nullopt);
    std::fprintf(stderr, "export: wrote %s\n", out->c_str());
    return 0;
  };
}

const CommandRegistration kTrainCommand{{"train", register_train,
                                       "Train the re-splitting policy with TD3 on a problem set", 30, true}};
const CommandRegistration kExportCommand{{"export", register_export,
                                       "Export a training checkpoint's actor as a TorchScript policy", 40, false}};
}  // namespace atrs::apps
