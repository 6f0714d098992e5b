#include "atrs/rl/trainer.hpp"

#include <omp.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <mutex>
#include <numeric>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <utility>

#include <nlohmann/json.hpp>

#include "atrs/dist/comm.hpp"
#include "atrs/rl/policy.hpp"
#include "atrs/rl/td3.hpp"
#include "atrs/rl/torchscript_policy.hpp"
#include "atrs/solver/json_io.hpp"

namespace atrs::rl {

namespace fs = std::filesystem;

namespace {

constexpr const char* kCheckpointFormat = "atrs-checkpoint/1";
constexpr const char* kLogHeader =
    "episodes,wall_s,batch_episodes,success_rate,iterations_mean,k_base_mean,iteration_ratio,reward_mean,"
    "splits_mean,critic_loss,actor_loss,exploration_noise,buffer_size,rollout_s,network_s";

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }


/// Instance of episode k: epoch-wise permutations of the set, fixed by the seed.
int instance_of_episode(int k, int n, std::uint64_t seed) {
  const int epoch = k / n;
  std::vector<int> perm(n);
  std::iota(perm.begin(), perm.end(), 0);
  SplitMix64 rng(splitmix64_mix(seed + 0x51ed270b27a3ULL * static_cast<std::uint64_t>(epoch + 1)));
  for (int i = n - 1; i > 0; --i) std::swap(perm[i], perm[rng.below(static_cast<std::uint64_t>(i + 1))]);
  return perm[k % n];
}

/// Accumulates the episodes of one log row.
struct LogBatch {
  int episodes = 0, successes = 0;
  double iterations = 0, k_base = 0, reward = 0, splits = 0;
  double critic_loss = 0, actor_loss = 0;
  int critic_updates = 0, actor_updates = 0;
};

struct Checkpointed {
  int episodes = 0;
  std::int64_t owed_steps = 0;  ///< distributed: lockstep-step equivalents of the last round, whose updates are due
  int ranks = 1;                ///< processes of the run that wrote it
  double wall_time = 0;  ///< summed over runs
  std::uint64_t action_rng = 0, sample_rng = 0;
  std::string log;       ///< log.csv rows so far (without header)
  std::string split_log; ///< splits.csv rows so far (without header)
};

std::string settings_json_for_compare(TrainSettings s) {
  s.episodes = 0;
  return train_settings_to_json(s, -1);
}

void write_checkpoint(const std::string& path, const TrainSettings& st, const Td3Agent& agent,
                      const ReplayBuffer& buffer, const Checkpointed& c) {
  torch::serialize::OutputArchive ar;
  ar.write("format", c10::IValue(std::string(kCheckpointFormat)));
  ar.write("settings", c10::IValue(train_settings_to_json(st, -1)));
  torch::serialize::OutputArchive agent_ar;
  agent.save(agent_ar);
  ar.write("agent", agent_ar);
  const auto n = static_cast<std::int64_t>(buffer.size());
  torch::Tensor obs = torch::empty({n, kObsDim}), act = torch::empty({n, kActDim}), rew = torch::empty({n}),
                next = torch::empty({n, kObsDim}), done = torch::empty({n});
  for (std::int64_t k = 0; k < n; ++k) {
    const Transition& t = buffer.at(static_cast<std::size_t>(k));
    std::copy(t.obs.begin(), t.obs.end(), obs.data_ptr<float>() + k * kObsDim);
    std::copy(t.action.begin(), t.action.end(), act.data_ptr<float>() + k * kActDim);
    rew.data_ptr<float>()[k] = t.reward;
    std::copy(t.next_obs.begin(), t.next_obs.end(), next.data_ptr<float>() + k * kObsDim);
    done.data_ptr<float>()[k] = t.done ? 1.0f : 0.0f;
  }
  ar.write("buffer_obs", obs);
  ar.write("buffer_act", act);
  ar.write("buffer_reward", rew);
  ar.write("buffer_next_obs", next);
  ar.write("buffer_done", done);
  ar.write("episodes", torch::tensor(static_cast<std::int64_t>(c.episodes), torch::kInt64));
  ar.write("owed_steps", torch::tensor(c.owed_steps, torch::kInt64));
  ar.write("ranks", torch::tensor(static_cast<std::int64_t>(c.ranks), torch::kInt64));
  ar.write("wall_time", torch::tensor(c.wall_time, torch::kFloat64));
  ar.write("action_rng", torch::tensor(to_i64(c.action_rng), torch::kInt64));
  ar.write("sample_rng", torch::tensor(to_i64(c.sample_rng), torch::kInt64));
  ar.write("log", c10::IValue(c.log));
  ar.write("split_log", c10::IValue(c.split_log));
  write_file_atomically(path, [&](const std::string& tmp) { ar.save_to(tmp); });
}

std::string read_string(torch::serialize::InputArchive& ar, const std::string& key) {
  c10::IValue v;
  ar.read(key, v);
  if (!v.isString()) throw std::invalid_argument("field '" + key + "' is not a string");
  return v.toStringRef();
}

torch::serialize::InputArchive open_checkpoint(const std::string& path, TrainSettings* settings) {
  torch::serialize::InputArchive ar;
  try {
    if (!fs::is_regular_file(path)) throw std::invalid_argument("no such file");
    ar.load_from(path);
    if (read_string(ar, "format") != kCheckpointFormat) throw std::invalid_argument("field 'format' is not " + std::string(kCheckpointFormat));
    *settings = train_settings_from_json(read_string(ar, "settings"));
  } catch (const c10::Error& e) {
    throw std::invalid_argument("checkpoint " + path + ": not a readable ATRS checkpoint (" +
                                std::string(e.what_without_backtrace()).substr(0, 200) + ")");
  } catch (const std::exception& e) {
    throw std::invalid_argument("checkpoint " + path + ": " + e.what());
  }
  return ar;
}

void load_checkpoint_state(const std::string& path, torch::serialize::InputArchive& ar, Td3Agent& agent,
                           ReplayBuffer& buffer, Checkpointed& c) {
  try {
    torch::serialize::InputArchive agent_ar;
    ar.read("agent", agent_ar);
    agent.load(agent_ar);
    torch::Tensor obs = read_tensor(ar, "buffer_obs"), act = read_tensor(ar, "buffer_act"),
                  rew = read_tensor(ar, "buffer_reward"), next = read_tensor(ar, "buffer_next_obs"),
                  done = read_tensor(ar, "buffer_done");
    const std::int64_t n = obs.size(0);
    if (obs.size(1) != kObsDim || act.size(0) != n || act.size(1) != kActDim || rew.size(0) != n ||
        next.size(0) != n || done.size(0) != n)
      throw std::invalid_argument("replay buffer tensors have inconsistent shapes");
    obs = obs.contiguous(), act = act.contiguous(), rew = rew.contiguous(), next = next.contiguous(), done = done.contiguous();
    for (std::int64_t k = 0; k < n; ++k) {
      Transition tr;
      std::copy_n(obs.data_ptr<float>() + k * kObsDim, kObsDim, tr.obs.begin());
      std::copy_n(act.data_ptr<float>() + k * kActDim, kActDim, tr.action.begin());
      tr.reward = rew.data_ptr<float>()[k];
      std::copy_n(next.data_ptr<float>() + k * kObsDim, kObsDim, tr.next_obs.begin());
      tr.done = done.data_ptr<float>()[k] > 0.5f;
      buffer.push(tr);
    }
    c.episodes = static_cast<int>(read_tensor(ar, "episodes").item<std::int64_t>());
    torch::Tensor t;  // absent from checkpoints of single-process runs before distributed training
    c.owed_steps = ar.try_read("owed_steps", t) ? t.item<std::int64_t>() : 0;
    c.ranks = ar.try_read("ranks", t) ? static_cast<int>(t.item<std::int64_t>()) : 1;
    c.wall_time = read_tensor(ar, "wall_time").item<double>();
    c.action_rng = to_u64(read_tensor(ar, "action_rng").item<std::int64_t>());
    c.sample_rng = to_u64(read_tensor(ar, "sample_rng").item<std::int64_t>());
    c.log = read_string(ar, "log");
    c10::IValue splits;  // absent from checkpoints written before splits.csv survived a resume
    if (ar.try_read("split_log", splits) && splits.isString()) c.split_log = splits.toStringRef();
  } catch (const c10::Error& e) {
    throw std::invalid_argument("checkpoint " + path + ": corrupt (" +
                                std::string(e.what_without_backtrace()).substr(0, 200) + ")");
  } catch (const std::exception& e) {
    throw std::invalid_argument("checkpoint " + path + ": " + e.what());
  }
}

// ---- Distributed training (header: "Distributed training") ----

/// An episode an actor rank finished: what the learner's log needs.
struct EpisodeStat {
  int episode = 0, instance = 0, iterations = 0, splits = 0;
  int success = 0;
  double ret = 0;
};
static_assert(std::is_trivially_copyable<Transition>::value && std::is_trivially_copyable<EpisodeStat>::value,
              "sent as bytes");

/// The learner's word at the start of a round.
struct RoundControl {
  int stop = 0;           ///< 1: no more rounds
  int round_start = 0, round_end = 0;
  int random_phase = 0;   ///< the warm-up's actions (buffer below learn_start)
};

/// Byte packing between the ranks of one job, in native byte order (every rank runs the same
/// binary on the same architecture).
struct Packer {
  std::string bytes;
  template <class T>
  void put(const T& x) {
    static_assert(std::is_trivially_copyable<T>::value, "bytes");
    bytes.append(reinterpret_cast<const char*>(&x), sizeof x);
  }
  template <class T>
  void put_vector(const std::vector<T>& v) {
    put(static_cast<std::uint64_t>(v.size()));
    if (!v.empty()) bytes.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  void put_string(const std::string& t) {
    put(static_cast<std::uint64_t>(t.size()));
    bytes += t;
  }
};
struct Unpacker {
  const std::string& bytes;
  std::size_t at = 0;
  void need(std::size_t n) const {
    if (at + n > bytes.size()) throw std::runtime_error("distributed training: truncated message");
  }
  template <class T>
  T get() {
    need(sizeof(T));
    T x;
    std::memcpy(&x, bytes.data() + at, sizeof x);
    at += sizeof x;
    return x;
  }
  template <class T>
  std::vector<T> get_vector() {
    const auto n = static_cast<std::size_t>(get<std::uint64_t>());
    need(n * sizeof(T));
    std::vector<T> v(n);
    if (n) std::memcpy(v.data(), bytes.data() + at, n * sizeof(T));
    at += n * sizeof(T);
    return v;
  }
  std::string get_string() {
    const auto n = static_cast<std::size_t>(get<std::uint64_t>());
    need(n);
    std::string t = bytes.substr(at, n);
    at += n;
    return t;
  }
};

/// The actor's parameters as bytes (float32, in parameters() order) and back.
std::string actor_weights(Actor& actor) {
  std::string out;
  for (const auto& p : actor->parameters()) {
    const torch::Tensor t = p.detach().to(torch::kFloat32).contiguous();
    out.append(reinterpret_cast<const char*>(t.data_ptr<float>()), static_cast<std::size_t>(t.numel()) * sizeof(float));
  }
  return out;
}
void load_actor_weights(Actor& actor, const std::string& bytes) {
  torch::NoGradGuard no_grad;
  std::size_t at = 0;
  for (auto& p : actor->parameters()) {
    const std::size_t n = static_cast<std::size_t>(p.numel()) * sizeof(float);
    if (at + n > bytes.size()) throw std::runtime_error("distributed training: actor weights too short");
    torch::Tensor t = torch::empty_like(p, torch::kFloat32);
    std::memcpy(t.data_ptr<float>(), bytes.data() + at, n);
    p.copy_(t);
    at += n;
  }
  if (at != bytes.size()) throw std::runtime_error("distributed training: actor weights of another network");
}

/// The action and exploration generator of an actor rank in a round: a function of the seed,
/// the round and the rank only, so a run is the same whatever the timing.
std::uint64_t actor_rng_state(std::uint64_t seed, int round_start, int rank) {
  return splitmix64_mix(seed ^ (0x9e3779b97f4a7c15ULL * static_cast<std::uint64_t>(round_start + 1)) ^
                        (0xc2b2ae3d27d4eb4fULL * static_cast<std::uint64_t>(rank)));
}

/// K_base of every instance: the fixed structure's iterations (its cap when it fails) and success.
/// In a distributed run each rank computes instances i % ranks == rank and all ranks exchange them.
std::vector<Outcome> compute_k_base(const std::vector<Problem>& problems, const EnvSettings& env) {
  dist::Comm& comm = dist::Comm::world();
  std::vector<Outcome> k(problems.size(), Outcome{env.solver.max_iterations, false});
  std::vector<std::exception_ptr> errors(problems.size());
#pragma omp parallel for schedule(dynamic, 1)
  for (int i = 0; i < static_cast<int>(problems.size()); ++i) {
    if (!dist::owns(i, comm)) continue;
    try {
      ResplitEnv e(problems[i], 0, env);
      k[i] = e.continue_without_splits();
    } catch (...) {
      errors[i] = std::current_exception();
    }
  }
  for (std::size_t i = 0; i < errors.size(); ++i)
    if (errors[i]) {
      try {
        std::rethrow_exception(errors[i]);
      } catch (const std::exception& e) {
        throw std::invalid_argument("problem " + std::to_string(i) + ": " + e.what());
      }
    }
  if (comm.distributed()) {
    Packer mine;
    std::vector<Outcome> own;
    for (int i = comm.rank(); i < static_cast<int>(k.size()); i += comm.size()) own.push_back(k[static_cast<std::size_t>(i)]);
    mine.put_vector(own);
    const auto all = comm.all_gather(mine.bytes);
    for (int r = 0; r < comm.size(); ++r) {
      Unpacker u{all[static_cast<std::size_t>(r)]};
      const auto theirs = u.get_vector<Outcome>();
      for (std::size_t j = 0; j < theirs.size(); ++j) k[static_cast<std::size_t>(r) + j * comm.size()] = theirs[j];
    }
  }
  return k;
}

/// One persistent thread that runs jobs handed to it (the TD3 learner). A fresh std::async thread
/// per step cost ~6 ms per update in LibTorch's per-thread set-up (measured: 16.4 vs 10.2 ms).
class Worker {
 public:
  Worker() : thread_([this] { loop(); }) {}
  ~Worker() {
    {
      std::lock_guard<std::mutex> lk(m_);
      quit_ = true;
    }
    cv_.notify_all();
    thread_.join();
  }
  void start(std::function<void()> job) {
    {
      std::lock_guard<std::mutex> lk(m_);
      job_ = std::move(job);
      busy_ = true;
      error_ = nullptr;
    }
    cv_.notify_all();
  }
  /// Waits for the job; rethrows its exception.
  void wait() {
    std::unique_lock<std::mutex> lk(m_);
    cv_.wait(lk, [this] { return !busy_; });
    if (error_) std::rethrow_exception(std::exchange(error_, nullptr));
  }

 private:
  void loop() {
    std::unique_lock<std::mutex> lk(m_);
    for (;;) {
      cv_.wait(lk, [this] { return quit_ || busy_; });
      if (quit_) return;
      auto job = std::move(job_);
      lk.unlock();
      std::exception_ptr err;
      try {
        job();
      } catch (...) {
        err = std::current_exception();
      }
      lk.lock();
      error_ = err;
      busy_ = false;
      cv_.notify_all();
    }
  }
  std::mutex m_;
  std::condition_variable cv_;
  std::function<void()> job_;
  bool busy_ = false, quit_ = false;
  std::exception_ptr error_;
  std::thread thread_;
};

struct Slot {
  std::unique_ptr<ResplitEnv> env;
  int episode = 0;   ///< global index of the slot's episode
  int instance = 0;
  double ret = 0;
  int splits = 0;
  StepResult last;
  std::exception_ptr error;
  // Counterfactual credit (CreditSettings): the split whose continuation is not yet known.
  bool pending = false;
  Transition pending_t;
  double pending_r_act = 0;
  std::string pending_row;  ///< splits.csv row of the pending split, without its reward columns
  double c0 = 1, c_prev = 1;  ///< C_0 and C_{k-1}
  bool explored = false;      ///< the episode's one in-episode forced split has been made (explore_forks = 0)
  int forks_left = 0;         ///< counterfactual exploration forks still allowed this episode
  std::optional<std::pair<int, Action>> fork;  ///< this step's exploratory split, made on a copy
  std::optional<Transition> fork_t;            ///< ... and its credited transition
  std::string fork_row;
  std::optional<Outcome> continuation;  ///< C_k of the pending split, computed before the next split
};

}  // namespace

TrainSummary train(const TrainSettings& settings_in, const std::vector<Problem>& problems, const TrainOptions& opt) {
  const auto t_start = Clock::now();
  TrainSettings st = settings_in;
  st.env.solver.num_threads = 1;  // parallelism is across environments (see the header)
  st.validate();
  if (problems.empty()) throw std::invalid_argument("train: the problem set is empty");
  if (opt.out_dir.empty()) throw std::invalid_argument("--out: an output directory is required");
  for (std::size_t i = 0; i < problems.size(); ++i) {
    try {
      validate(problems[i]);
    } catch (const std::exception& e) {
      throw std::invalid_argument("problem " + std::to_string(i) + ": " + e.what());
    }
  }
  // Distributed (header): rank 0 learns and writes every file, the other ranks only step
  // environments, so only rank 0 needs the output directory.
  dist::Comm& comm = dist::Comm::world();
  enum class Role { Solo, Learner, Actor };
  const Role role = !comm.distributed() ? Role::Solo : comm.rank() == 0 ? Role::Learner : Role::Actor;
  if (role != Role::Actor) check_writable_directory(opt.out_dir, "--out");
  // Temporaries of a run that was killed mid-write (write_file_atomically names them FILE.tmp.*);
  // the files themselves are whole, old or new.
  if (role != Role::Actor) {
    for (const auto& entry : fs::directory_iterator(opt.out_dir)) {
      const std::string name = entry.path().filename().string();
      for (const char* f : {"checkpoint.pt.tmp.", "log.csv.tmp.", "k_base.csv.tmp.", "splits.csv.tmp."})
        if (name.rfind(f, 0) == 0) {
          std::error_code ec;
          fs::remove(entry.path(), ec);
        }
    }
  }

  const std::string ckpt_path = (fs::path(opt.out_dir) / "checkpoint.pt").string();
  const std::string log_path = (fs::path(opt.out_dir) / "log.csv").string();

  const int threads = opt.threads > 0 ? opt.threads
                      : comm.distributed() ? comm.default_threads()  // the node's cores shared among its ranks
                                           : std::max(1, omp_get_num_procs());
  omp_set_num_threads(threads);
  // One LibTorch and one OpenBLAS thread for the networks: with two LibTorch threads a batch-512
  // TD3 update is 3-4x slower on the 2-core machine (atrs_bench_td3, docs/BENCHMARKS.md). Every
  // core steps environments, the learner thread's updates included: an update (~7 ms) is shorter
  // than a step of the environments (~20 ms), so a core reserved for it idled ~2/3 of the time
  // (measured on 2 cores: 320 episodes took 34.5 s with one environment thread, 21.6 s with two;
  // the results do not depend on the thread count, the logs are identical).
  set_network_threads(1);
  const int env_threads = threads;

  Td3Agent agent(st.td3, st.seed, network_obs_dim(st.env.observation));
  ReplayBuffer buffer(static_cast<std::size_t>(st.td3.buffer_size));
  Checkpointed c;
  c.action_rng = splitmix64_mix(st.seed ^ 0xac710aULL);
  c.sample_rng = splitmix64_mix(st.seed ^ 0x5a3b1eULL);
  c.ranks = comm.size();
  if (opt.resume && role != Role::Actor) {
    TrainSettings saved;
    auto ar = open_checkpoint(ckpt_path, &saved);
    saved.env.solver.num_threads = 1;
    if (settings_json_for_compare(saved) != settings_json_for_compare(st))
      throw std::invalid_argument("--resume: the settings differ from those of " + ckpt_path +
                                  " (only 'episodes' may change)");
    load_checkpoint_state(ckpt_path, ar, agent, buffer, c);
    if (c.ranks != comm.size() && opt.on_message)
      opt.on_message("resuming a run of " + std::to_string(c.ranks) + " process(es) on " + std::to_string(comm.size()) +
                     ": valid, but not the weights an uninterrupted run would give");
    c.ranks = comm.size();
  }
  SplitMix64 action_rng(c.action_rng), sample_rng(c.sample_rng);

  TrainSummary sum;
  const auto t_base = Clock::now();
  const std::vector<Outcome> base = compute_k_base(problems, st.env);
  std::vector<int> k_base(base.size());
  for (std::size_t i = 0; i < base.size(); ++i) k_base[i] = base[i].iterations;
  sum.baseline_time = seconds_since(t_base);
  const CreditSettings& credit = st.credit;
  auto cost = [&](const Outcome& o) {
    return o.success ? static_cast<double>(o.iterations) : credit.failure_factor * st.env.solver.max_iterations;
  };
  if (role != Role::Actor) {
    std::ostringstream os;
    os << "instance,k_base,success\n";
    for (std::size_t i = 0; i < k_base.size(); ++i) os << i << ',' << k_base[i] << ',' << (base[i].success ? 1 : 0) << '\n';
    write_text_file((fs::path(opt.out_dir) / "k_base.csv").string(), os.str());
  }

  const int n_inst = static_cast<int>(problems.size());
  const std::size_t learn_start = static_cast<std::size_t>(std::max(st.td3.batch_size, st.td3.warmup_transitions));
  LogBatch batch;
  RulePolicy teacher(st.demo.rule);
  int episodes = c.episodes;
  const int episodes_at_start = episodes;
  double next_log = (episodes / st.log_every + 1) * st.log_every;
  double next_ckpt = (episodes / st.checkpoint_every + 1) * st.checkpoint_every;
  const double wall_before = c.wall_time;
  std::int64_t owed_steps = c.owed_steps;
  const int horizon = st.schedule_episodes > 0 ? st.schedule_episodes : st.episodes;  // of the schedules
  auto noise_std = [&](int ep) {
    const double f = horizon > 1 ? std::min(1.0, static_cast<double>(ep) / (horizon - 1)) : 1.0;
    return st.td3.exploration_noise_start + f * (st.td3.exploration_noise_end - st.td3.exploration_noise_start);
  };
  auto explore_prob = [&](int ep) {
    const double f = horizon > 1 ? std::min(1.0, static_cast<double>(ep) / (horizon - 1)) : 1.0;
    return credit.explore_start + f * (credit.explore_end - credit.explore_start);
  };

  // splits.csv: every credited split of this run (counterfactual credit).
  const std::string split_header =
      "episode,instance,segment,segments,iteration,spatial_ratio,time_offset,inflation,explored,saving,r_act,cost,"
      "success\n";
  std::string split_log = c.split_log;  // the rows of the run so far (a resume continues them)
  const std::string split_log_path = (fs::path(opt.out_dir) / "splits.csv").string();
  auto save_all = [&] {
    c.episodes = episodes;
    c.owed_steps = owed_steps;
    c.wall_time = wall_before + seconds_since(t_start);
    c.split_log = split_log;
    if (st.credit.counterfactual) write_text_file(split_log_path, split_header + split_log);
    c.action_rng = action_rng.state();
    c.sample_rng = sample_rng.state();
    write_checkpoint(ckpt_path, st, agent, buffer, c);
    sum.checkpoint = ckpt_path;
  };
  auto write_log = [&] {
    write_text_file(log_path, std::string(kLogHeader) + "\n" + c.log);
  };
  auto flush_log_row = [&] {
    if (batch.episodes == 0) return;
    const double n = batch.episodes;
    char row[512];
    std::snprintf(row, sizeof row, "%d,%.3f,%d,%.4f,%.2f,%.2f,%.4f,%.4f,%.3f,%.6g,%.6g,%.4f,%zu,%.3f,%.3f\n", episodes,
                  wall_before + seconds_since(t_start), batch.episodes, batch.successes / n, batch.iterations / n,
                  batch.k_base / n, batch.k_base > 0 ? batch.iterations / batch.k_base : 0.0, batch.reward / n,
                  batch.splits / n, batch.critic_updates ? batch.critic_loss / batch.critic_updates : 0.0,
                  batch.actor_updates ? batch.actor_loss / batch.actor_updates : 0.0, noise_std(episodes),
                  buffer.size(), sum.rollout_time, sum.network_time);
    c.log += row;
    write_log();
    if (opt.progress) {
      TrainProgress p;
      p.episodes = episodes;
      p.total = st.episodes;
      p.success_rate = batch.successes / n;
      p.iterations_mean = batch.iterations / n;
      p.k_base_mean = batch.k_base / n;
      p.reward_mean = batch.reward / n;
      p.elapsed = wall_before + seconds_since(t_start);
      const double rate = (episodes - episodes_at_start) / std::max(1e-9, seconds_since(t_start));
      p.eta = rate > 0 ? (st.episodes - episodes) / rate : 0.0;
      opt.progress(p);
    }
    batch = LogBatch{};
  };

  std::vector<Slot> slots(static_cast<std::size_t>(st.parallel_envs));
  Worker learner;
  learner.start([] { set_network_threads(1); });  // LibTorch's thread count is per thread too
  learner.wait();
  // An episode that ended: into the log batch.
  auto record_episode = [&](const EpisodeStat& e) {
    batch.episodes += 1;
    batch.successes += e.success;
    batch.iterations += e.iterations;
    batch.k_base += k_base[static_cast<std::size_t>(e.instance)];
    batch.reward += e.ret;
    batch.splits += e.splits;
    ++episodes;
    if (episodes >= next_log) {
      flush_log_row();
      while (next_log <= episodes) next_log += st.log_every;
    }
  };
  // An actor rank's round: what goes to the learner.
  std::vector<Transition> outbox_transitions;
  std::vector<EpisodeStat> outbox_episodes;
  std::int64_t round_steps = 0;  ///< environment decision steps (an actor rank's round)
  auto push = [&](const Transition& t) {
    if (role == Role::Actor)
      outbox_transitions.push_back(t);
    else
      buffer.push(t);
  };
  // An episode that ends: logged (or, on an actor rank, sent), its slot freed.
  auto finish_episode = [&](Slot& s) {
    const Outcome o = s.env->outcome();
    const EpisodeStat e{s.episode, s.instance, o.iterations, s.splits, o.success ? 1 : 0, s.ret};
    s.env.reset();
    if (role == Role::Actor)
      outbox_episodes.push_back(e);
    else
      record_episode(e);
  };
  // Once, when the warm-up buffer (the teacher's transitions) is full: clone the teacher. The TD3
  // updates of the same step (or round) follow, so updates() > 0 from then on (and after a
  // resume): no flag needed.
  auto clone_teacher_once = [&] {
    if (!st.demo.enabled || agent.updates() != 0) return;
    const auto t_bc = Clock::now();
    sum.bc_loss = agent.behaviour_clone(buffer, st.demo.bc_steps, st.demo.bc_lr, sample_rng);
    sum.network_time += seconds_since(t_bc);
    if (opt.on_message)
      opt.on_message("behaviour cloning: " + std::to_string(st.demo.bc_steps) + " steps on " +
                     std::to_string(buffer.size()) + " teacher transitions, loss " + std::to_string(sum.bc_loss));
  };
  // n TD3 updates on batches sampled from the buffer; their losses go to the log batch.
  auto td3_updates = [&](std::int64_t n) {
    const auto t_upd = Clock::now();
    for (std::int64_t u = 0; u < n; ++u) {
      const UpdateInfo ui =
          agent.update(make_batch(buffer, buffer.sample_indices(static_cast<std::size_t>(st.td3.batch_size), sample_rng)));
      batch.critic_loss += ui.critic_loss;
      batch.critic_updates += 1;
      if (ui.actor_updated) {
        batch.actor_loss += ui.actor_loss;
        batch.actor_updates += 1;
      }
    }
    sum.network_time += seconds_since(t_upd);
  };

  // One round: the episodes up to the next multiple of round_episodes (or checkpoint, or the
  // end). Rounds end at fixed episode counts, so an interrupted and resumed run makes the same
  // rounds as an uninterrupted one.
  auto round_end_after = [&](int ep) {
    return std::min({st.episodes, (ep / st.round_episodes + 1) * st.round_episodes, static_cast<int>(next_ckpt)});
  };
  // The rollout of episodes `todo` (global indices, in order), stepped in lockstep on
  // parallel_envs slots; a slot whose episode ends starts the next one at once, so batches stay
  // full. Solo: TD3 updates run beside every step. Actor rank: no updates; transitions and
  // finished episodes go to the outbox; the warm-up phase is the learner's word.
  std::vector<int> todo;
  std::optional<bool> fixed_random_phase;
  auto rollout = [&]() {
    std::size_t next_todo = 0;
    // Starts episodes in slot e until one needs a decision (true) or the round is all started.
    auto refill = [&](int e) {
      Slot& s = slots[static_cast<std::size_t>(e)];
      while (next_todo < todo.size()) {
        s.episode = todo[next_todo++];
        s.instance = instance_of_episode(s.episode, n_inst, st.seed);
        s.env = std::make_unique<ResplitEnv>(problems[s.instance], k_base[s.instance], st.env);
        s.ret = 0;
        s.splits = 0;
        s.error = nullptr;
        s.pending = false;
        s.explored = false;
        s.forks_left = credit.explore_forks;
        s.fork.reset();
        s.continuation.reset();
        s.c0 = s.c_prev = std::max(1.0, cost(base[s.instance]));
        if (!s.env->done()) return true;
        finish_episode(s);  // solved within its first interval, before any decision
      }
      return false;
    };
    std::vector<int> active;
    for (int e = 0; e < st.parallel_envs; ++e)
      if (refill(e)) active.push_back(e);
    const std::size_t nslots = slots.size();
    std::vector<std::vector<Observation>> obs_before(nslots);
    std::vector<std::vector<Action>> actions(nslots);
    std::vector<char> exploring(nslots, 0);
    while (!active.empty()) {
      round_steps += static_cast<std::int64_t>(active.size());
      sum.decision_steps += static_cast<std::int64_t>(active.size());
      std::fill(exploring.begin(), exploring.end(), 0);
      const double zeta = std::max(0.0, 1.0 - episodes / std::max(1.0, st.guidance_decay_episodes));
      const double sigma = noise_std(episodes);
      // Batched inference over every agent of every running environment.
      const auto t_net = Clock::now();
      std::int64_t total = 0;
      for (int e : active) total += slots[e].env->num_segments();
      const bool random_phase = fixed_random_phase ? *fixed_random_phase : buffer.size() < learn_start;
      torch::Tensor out;
      if (!random_phase) {
        torch::Tensor obs = torch::empty({total, kObsDim});
        float* p = obs.data_ptr<float>();
        for (int e : active)
          for (const Observation& o : slots[e].env->observations()) p = std::copy(o.begin(), o.end(), p);
        out = agent.act(obs).contiguous();
      }
      std::int64_t row = 0;
      for (int e : active) {
        obs_before[e] = slots[e].env->observations();
        actions[e].resize(obs_before[e].size());
        // Warm-up: uniformly random actions, or the teacher's with exploration noise.
        const std::vector<Action> demo =
            random_phase && st.demo.enabled ? teacher.act(obs_before[e]) : std::vector<Action>();
        for (std::size_t j = 0; j < actions[e].size(); ++j) {
          Action& a = actions[e][j];
          for (int d = 0; d < kActDim; ++d) {
            const double v = !random_phase     ? out.data_ptr<float>()[row * kActDim + d] + sigma * action_rng.normal()
                             : st.demo.enabled ? demo[j][static_cast<std::size_t>(d)] + sigma * action_rng.normal()
                                               : action_rng.uniform(-1.0, 1.0);
            a[d] = static_cast<float>(std::clamp(v, -1.0, 1.0));
          }
          if (credit.counterfactual && random_phase && !st.demo.enabled) a[0] = -1.0f;  // no bids: splits come from exploration
          ++row;
        }
        // Exploration of the split decision: with probability p per step one random agent bids
        // (gate 1) with uniformly random split parameters.
        Slot& se = slots[static_cast<std::size_t>(e)];
        se.fork.reset();
        // With explore_forks, the exploratory split is made on a copy of the environment while
        // the episode has not split yet (so that C_{k-1} = C_0 is known); otherwise in the episode.
        const bool can_explore = credit.explore_forks > 0 ? se.forks_left > 0 && se.splits == 0 && !se.pending
                                                          : !se.explored;
        if (credit.counterfactual && can_explore && !actions[e].empty() &&
            action_rng.uniform01() < (random_phase ? credit.explore_warmup : explore_prob(episodes))) {
          const std::size_t j = static_cast<std::size_t>(action_rng.below(actions[e].size()));
          Action forked = actions[e][j];
          Action& a = credit.explore_forks > 0 ? forked : actions[e][j];
          if (credit.explore_forks > 0) {
            --se.forks_left;
          } else {  // in the episode: once per episode
            se.explored = true;
            exploring[static_cast<std::size_t>(e)] = 1;
          }
          a[0] = 1.0f;
          if (action_rng.uniform01() < credit.explore_neutral) {
            // The oracle's family (docs/BENCHMARKS.md): arc-length midpoint, neutral time ratio,
            // eta in {0, 0.15, 0.3}.
            a[1] = a[2] = 0.0f;
            a[3] = std::array<float, 3>{-1.0f, 0.5f, 1.0f}[action_rng.below(3)];
          } else {
            for (int d = 1; d < kActDim; ++d) a[d] = static_cast<float>(action_rng.uniform(-1.0, 1.0));
          }
          if (credit.explore_forks > 0) se.fork = std::make_pair(static_cast<int>(j), forked);
        }
      }
      sum.network_time += seconds_since(t_net);

      // TD3 updates (on the buffer as it was before this step) run on their own thread while the
      // environments advance, so the result does not depend on timing: the buffer is only
      // appended to after both finish.
      const bool learning = role == Role::Solo && buffer.size() >= learn_start;
      if (learning) {
        clone_teacher_once();
        learner.start([&] { td3_updates(st.td3.updates_per_step); });
      }
      const auto t_roll = Clock::now();
#pragma omp parallel for schedule(dynamic, 1) num_threads(env_threads)
      for (int k = 0; k < static_cast<int>(active.size()); ++k) {
        Slot& s = slots[active[k]];
        try {
          // A second split makes the pending one's continuation C_k observable only on a copy.
          if (credit.counterfactual && s.pending && s.env->elected(actions[active[k]]))
            s.continuation = s.env->continue_without_splits();
          s.fork_t.reset();
          if (s.fork) {  // counterfactual exploration: the split on a copy, credited against C_0
            ResplitEnv copy(*s.env);
            std::vector<Action> only(static_cast<std::size_t>(copy.num_segments()), kNoSplitAction);
            only[static_cast<std::size_t>(s.fork->first)] = s.fork->second;
            if (copy.elected(only)) {
              const StepResult fr = copy.step(only, zeta);
              const Outcome o = copy.continue_without_splits();
              Transition t;
              t.obs = s.env->observations()[static_cast<std::size_t>(s.fork->first)];
              t.action = s.fork->second;
              t.next_obs = t.obs;
              t.done = true;
              const double c = cost(o);
              t.reward = static_cast<float>(credit.saving * (s.c0 - c) / s.c0 + fr.split_reward);
              s.fork_t = t;
              const SplitParams sp = decode_action(t.action);
              char row[256];
              std::snprintf(row, sizeof row, "%d,%d,%d,%d,%d,%.3f,%.3f,%.3f,2,%.4f,%.4f,%.0f,%d\n", episodes, s.instance,
                            s.fork->first, s.env->num_segments(), s.env->iterations(), sp.spatial_ratio,
                            sp.time_offset, sp.inflation, (s.c0 - c) / s.c0, fr.split_reward, c, o.success ? 1 : 0);
              s.fork_row = row;
            }
          }
          s.last = s.env->step(actions[active[k]], zeta);
        } catch (...) {
          s.error = std::current_exception();
        }
      }
      sum.rollout_time += seconds_since(t_roll);
      if (learning) learner.wait();

      std::vector<int> still;
      for (int e : active) {
        Slot& s = slots[e];
        if (s.error) std::rethrow_exception(s.error);
        const StepResult& r = s.last;
        const auto& next = s.env->observations();
        if (credit.counterfactual) {
          auto finalize = [&](const Outcome& o) {
            const double c = cost(o);
            s.pending_t.reward = static_cast<float>(credit.saving * (s.c_prev - c) / s.c0 + s.pending_r_act);
            char tail[96];
            std::snprintf(tail, sizeof tail, ",%.4f,%.4f,%.0f,%d\n", (s.c_prev - c) / s.c0, s.pending_r_act, c,
                          o.success ? 1 : 0);
            split_log += s.pending_row + tail;
            s.ret += s.pending_t.reward;
            s.c_prev = c;
            push(s.pending_t);
            s.pending = false;
          };
          if (s.fork_t) {
            push(*s.fork_t);
            split_log += s.fork_row;
          }
          if (s.pending && s.continuation) finalize(*s.continuation);
          s.continuation.reset();
          for (std::size_t j = 0; j < obs_before[e].size(); ++j) {
            Transition t;
            t.obs = obs_before[e][j];
            t.action = actions[e][j];
            t.next_obs = next[static_cast<std::size_t>(r.next_index[j])];
            t.done = true;
            if (r.split && static_cast<int>(j) == *r.split) {
              s.pending = true;
              s.pending_t = t;
              s.pending_r_act = r.split_reward;
              const SplitParams sp = decode_action(t.action);
              char row[160];
              std::snprintf(row, sizeof row, "%d,%d,%zu,%zu,%d,%.3f,%.3f,%.3f,%d", episodes, s.instance, j,
                            obs_before[e].size(), s.env->iterations() - st.env.decision_interval, sp.spatial_ratio,
                            sp.time_offset, sp.inflation, exploring[static_cast<std::size_t>(e)] ? 1 : 0);
              s.pending_row = row;
            } else if (!(t.action[0] > st.env.gate_threshold) &&
                       action_rng.uniform01() < credit.keep_no_split / static_cast<double>(obs_before[e].size())) {
              push(t);  // reward 0: not splitting changes nothing
            }
          }
          if (r.done && s.pending) finalize(s.env->outcome());
        } else {
          double mean_r = 0;
          for (std::size_t j = 0; j < obs_before[e].size(); ++j) {
            Transition t;
            t.obs = obs_before[e][j];
            t.action = actions[e][j];
            t.reward = r.rewards[j];
            t.next_obs = next[static_cast<std::size_t>(r.next_index[j])];
            t.done = r.done;
            push(t);
            mean_r += r.rewards[j];
          }
          s.ret += mean_r / static_cast<double>(obs_before[e].size());
        }
        s.splits += r.split ? 1 : 0;
        if (r.done) {
          finish_episode(s);
          if (refill(e)) still.push_back(e);
        } else {
          still.push_back(e);
        }
      }
      active.swap(still);
    }
  };

  auto checkpoint_if_due = [&] {
    if (episodes >= next_ckpt || episodes >= st.episodes) {
      flush_log_row();
      save_all();
      while (next_ckpt <= episodes) next_ckpt += st.checkpoint_every;
    }
  };
  if (role == Role::Solo) {
    while (episodes < st.episodes) {
      if (opt.interrupt && opt.interrupt->load()) {
        sum.interrupted = true;
        break;
      }
      const int round_end = round_end_after(episodes);
      todo.clear();
      for (int k = episodes; k < round_end; ++k) todo.push_back(k);
      rollout();
      checkpoint_if_due();
    }
  } else if (role == Role::Learner) {
    // Per round: the actor's weights out; the updates owed by the previous round (updates_per_step
    // per parallel_envs decision steps, on the buffer as it stood at the round's start) while the
    // actor ranks step their episodes; their transitions in, in rank order; the log in episode
    // order.
    for (;;) {
      const bool stop = episodes >= st.episodes || (opt.interrupt && opt.interrupt->load());
      sum.interrupted = stop && episodes < st.episodes;
      RoundControl ctl;
      ctl.stop = stop ? 1 : 0;
      ctl.round_start = episodes;
      ctl.round_end = stop ? episodes : round_end_after(episodes);
      ctl.random_phase = buffer.size() < learn_start ? 1 : 0;
      Packer word;
      word.put(ctl);
      word.put_string(ctl.random_phase || stop ? std::string() : actor_weights(agent.actor()));
      comm.broadcast(word.bytes);
      if (stop) break;
      if (buffer.size() >= learn_start) {
        clone_teacher_once();
        td3_updates(owed_steps * st.td3.updates_per_step);
      }
      const auto shares = comm.gather(std::string());
      std::vector<EpisodeStat> finished;
      std::int64_t env_steps = 0;
      for (int r = 1; r < comm.size(); ++r) {
        Unpacker u{shares[static_cast<std::size_t>(r)]};
        if (u.get<int>() != 0)
          throw std::runtime_error("train: rank " + std::to_string(r) + " of " + std::to_string(comm.size()) +
                                   " failed (" + u.get_string() + "); the last checkpoint is " + ckpt_path);
        for (const Transition& t : u.get_vector<Transition>()) buffer.push(t);
        const auto eps = u.get_vector<EpisodeStat>();
        finished.insert(finished.end(), eps.begin(), eps.end());
        split_log += u.get_string();
        const auto steps = u.get<std::int64_t>();
        env_steps += steps;
        sum.decision_steps += steps;
        sum.rollout_time += u.get<double>();
        sum.network_time += u.get<double>();
      }
      std::sort(finished.begin(), finished.end(),
                [](const EpisodeStat& a, const EpisodeStat& b) { return a.episode < b.episode; });
      if (static_cast<int>(finished.size()) != ctl.round_end - ctl.round_start)
        throw std::runtime_error("train: the actor ranks returned " + std::to_string(finished.size()) +
                                 " episodes of a round of " + std::to_string(ctl.round_end - ctl.round_start));
      for (const EpisodeStat& e : finished) record_episode(e);
      // The next round's updates: one per parallel_envs decision steps (a full lockstep step of
      // one process), so the update-to-data ratio is the single process's whatever the ranks.
      owed_steps = (env_steps + st.parallel_envs - 1) / st.parallel_envs;
      checkpoint_if_due();
    }
  } else {
    // Actor rank: rounds as the learner says, with its weights; episodes (k - round_start) %
    // actors == this actor's index; its generator a function of (seed, round, rank).
    const int actors = comm.size() - 1, me = comm.rank() - 1;
    for (;;) {
      const std::string msg = comm.broadcast(std::string());
      Unpacker u{msg};
      const auto ctl = u.get<RoundControl>();
      const std::string weights = u.get_string();
      if (ctl.stop) break;
      Packer out;
      try {
        dist::fault_point("train");
        if (!weights.empty()) load_actor_weights(agent.actor(), weights);
        todo.clear();
        for (int k = ctl.round_start; k < ctl.round_end; ++k)
          if ((k - ctl.round_start) % actors == me) todo.push_back(k);
        fixed_random_phase = ctl.random_phase != 0;
        episodes = ctl.round_start;  // noise, guidance and exploration schedules: the round's start
        action_rng = SplitMix64(actor_rng_state(st.seed, ctl.round_start, comm.rank()));
        outbox_transitions.clear();
        outbox_episodes.clear();
        split_log.clear();
        round_steps = 0;
        const double roll0 = sum.rollout_time, net0 = sum.network_time;
        rollout();
        out.put<int>(0);
        out.put_vector(outbox_transitions);
        out.put_vector(outbox_episodes);
        out.put_string(split_log);
        out.put(round_steps);
        out.put(sum.rollout_time - roll0);
        out.put(sum.network_time - net0);
      } catch (const std::exception& e) {
        out = Packer{};
        out.put<int>(1);
        out.put_string(e.what());
      }
      comm.gather(out.bytes);
    }
    sum.episodes = episodes;
    sum.wall_time = seconds_since(t_start);
    return sum;  // the learner writes every file
  }
  if (sum.interrupted) {
    flush_log_row();
    save_all();
  }
  if (c.log.empty()) write_log();
  sum.episodes = episodes;
  sum.updates = agent.updates();
  sum.wall_time = seconds_since(t_start);
  return sum;
}

}  // namespace atrs::rl

namespace atrs::rl {

void export_checkpoint(const std::string& checkpoint_path, const std::string& policy_path,
                       std::optional<double> min_time_tightness) {
  TrainSettings st;
  auto ar = open_checkpoint(checkpoint_path, &st);
  Actor actor(st.td3.hidden, network_obs_dim(st.env.observation));
  try {
    torch::serialize::InputArchive agent_ar, actor_ar;
    ar.read("agent", agent_ar);
    agent_ar.read("actor", actor_ar);
    actor->load(actor_ar);
  } catch (const c10::Error& e) {
    throw std::invalid_argument("checkpoint " + checkpoint_path + ": corrupt actor (" +
                                std::string(e.what_without_backtrace()).substr(0, 200) + ")");
  }
  try {
    save_actor_torchscript(actor, policy_path, fs::path(checkpoint_path).filename().string(),
                           nlohmann::json::parse(train_settings_to_json(st, -1)).at("env").dump(), min_time_tightness);
  } catch (const std::exception& e) {
    throw std::runtime_error("--out " + policy_path + ": cannot write the policy (" + std::string(e.what()) + ")");
  }
}

}  // namespace atrs::rl
