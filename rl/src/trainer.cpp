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
#include <limits>
#include <memory>
#include <mutex>
#include <numeric>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <tuple>
#include <utility>

#include <nlohmann/json.hpp>

#include "atrs/dist/comm.hpp"
#include "atrs/rl/credit.hpp"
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
  std::string validation_log; ///< validation.csv rows so far (without header)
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
  ar.write("validation_log", c10::IValue(c.validation_log));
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
    c10::IValue validation;  // absent from checkpoints written before validation
    if (ar.try_read("validation_log", validation) && validation.isString()) c.validation_log = validation.toStringRef();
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
  SplitCredit credit;         ///< C_0 and C_{k-1}
  bool explored = false;      ///< the episode's one in-episode forced split has been made (explore_forks = 0)
  int forks_left = 0;         ///< counterfactual exploration forks still allowed this episode
  std::optional<std::pair<int, Action>> fork;  ///< this step's exploratory split, made on a copy
  std::optional<Transition> fork_t;            ///< ... and its credited transition
  std::string fork_row;
  std::optional<Outcome> continuation;  ///< C_k of the pending split, computed before the next split
};

enum class Role { Solo, Learner, Actor };

/// The learner's current actor as a Policy, without noise: what validation runs.
class GreedyActor final : public Policy {
 public:
  explicit GreedyActor(Td3Agent& agent) : agent_(agent) {}
  std::vector<Action> act(const std::vector<Observation>& obs) override {
    torch::Tensor in = torch::empty({static_cast<std::int64_t>(obs.size()), kObsDim});
    float* p = in.data_ptr<float>();
    for (const Observation& o : obs) p = std::copy(o.begin(), o.end(), p);
    const torch::Tensor out = agent_.act(in).contiguous();
    std::vector<Action> a(obs.size());
    for (std::size_t j = 0; j < a.size(); ++j)
      std::copy_n(out.data_ptr<float>() + static_cast<std::int64_t>(j) * kActDim, kActDim, a[j].begin());
    return a;
  }

 private:
  Td3Agent& agent_;
};

constexpr const char* kValidationHeader = "episodes,ratio,success_rate,splits_mean,best\n";

/// The first validation.csv row (without header) of the lowest ratio: {ratio, episodes}; {inf, 0}
/// for none.
std::pair<double, int> lowest_validation(const std::string& rows) {
  std::pair<double, int> best{std::numeric_limits<double>::infinity(), 0};
  std::istringstream in(rows);
  for (std::string row; std::getline(in, row);) {
    const double ratio = std::stod(row.substr(row.find(',') + 1));
    if (ratio < best.first) best = {ratio, std::stoi(row)};
  }
  return best;
}

/// One call of train(): its settings, agent, buffer, log and schedules, and its steps. Distributed
/// (header): rank 0 learns and writes every file, the other ranks only step environments.
class TrainingRun {
 public:
  TrainingRun(const TrainSettings& settings, const std::vector<Problem>& problems, const TrainOptions& opt);
  Role role() const { return role_; }
  void solo_loop();
  void learner_loop();
  void actor_loop();
  TrainSummary finish();

 private:
  // Set-up. The solver runs on one thread: parallelism is across environments (see the header).
  static TrainSettings validated(TrainSettings s) {
    s.env.solver.num_threads = 1;
    s.validate();
    return s;
  }
  void clear_temporaries() const;
  void resume_from_checkpoint();
  void compute_baseline();
  // Schedules.
  double noise_std(int ep) const;
  double explore_prob(int ep) const;
  int round_end_after(int ep) const;
  // The training log, splits.csv and the checkpoint.
  void save_all(const std::string& checkpoint_path);
  void write_log() const;
  void flush_log_row();
  void record_episode(const EpisodeStat& e);
  void checkpoint_if_due();
  bool validate_actor();
  // Transitions and episodes; the learner's updates.
  void push(const Transition& t);
  void finish_episode(Slot& s);
  void clone_teacher_once();
  void td3_updates(std::int64_t n);
  // The rollout of todo_ and its parts.
  void rollout();
  bool refill(int e, std::size_t& next_todo);
  void choose_actions(const std::vector<int>& active, double sigma);
  void step_environments(const std::vector<int>& active, double zeta);
  void fork_split(Slot& s, double zeta);
  void credit_step(int e);

  TrainSettings st_;
  const std::vector<Problem>& problems_;
  const TrainOptions& opt_;
  const Clock::time_point t_start_ = Clock::now();
  dist::Comm& comm_ = dist::Comm::world();
  Role role_ = Role::Solo;
  std::string ckpt_path_, log_path_, split_log_path_, best_path_, validation_path_;
  int env_threads_ = 1;
  std::unique_ptr<Td3Agent> agent_;
  ReplayBuffer buffer_;
  Checkpointed c_;
  SplitMix64 action_rng_{0}, sample_rng_{0};
  TrainSummary sum_;
  std::vector<Outcome> base_;
  std::vector<int> k_base_;
  std::vector<Outcome> validation_base_;  // the fixed structure on each validation chain
  int n_inst_ = 0;
  std::size_t learn_start_ = 0;
  LogBatch batch_;
  RulePolicy teacher_;
  int episodes_ = 0, episodes_at_start_ = 0;
  double next_log_ = 0, next_ckpt_ = 0, wall_before_ = 0;
  std::int64_t owed_steps_ = 0;
  int horizon_ = 1;              // episodes of the exploration schedules
  std::string split_log_;        // splits.csv rows of the run so far (a resume continues them)
  std::vector<Slot> slots_;
  Worker learner_;
  // An actor rank's round: what goes to the learner.
  std::vector<Transition> outbox_transitions_;
  std::vector<EpisodeStat> outbox_episodes_;
  std::int64_t round_steps_ = 0;  // environment decision steps (an actor rank's round)
  // The round being rolled out, and per slot the step's observations, actions and exploration.
  std::vector<int> todo_;
  std::optional<bool> fixed_random_phase_;
  bool random_phase_ = false;
  std::vector<std::vector<Observation>> obs_before_;
  std::vector<std::vector<Action>> actions_;
  std::vector<char> exploring_;
};

constexpr const char* kSplitHeader =
    "episode,instance,segment,segments,iteration,spatial_ratio,time_offset,inflation,explored,saving,r_act,cost,"
    "success\n";

TrainingRun::TrainingRun(const TrainSettings& settings, const std::vector<Problem>& problems, const TrainOptions& opt)
    : st_(validated(settings)),
      problems_(problems),
      opt_(opt),
          buffer_(static_cast<std::size_t>(st_.td3.buffer_size)),
      teacher_(st_.demo.rule) {
  if (problems.empty()) throw std::invalid_argument("train: the problem set is empty");
  if (opt.out_dir.empty()) throw std::invalid_argument("--out: an output directory is required");
  for (std::size_t i = 0; i < problems.size(); ++i) {
    try {
      validate(problems[i]);
    } catch (const std::exception& e) {
      throw std::invalid_argument("problem " + std::to_string(i) + ": " + e.what());
    }
  }
  role_ = !comm_.distributed() ? Role::Solo : comm_.rank() == 0 ? Role::Learner : Role::Actor;
  if (role_ != Role::Actor) {  // only rank 0 needs the output directory
    check_writable_directory(opt.out_dir, "--out");
    clear_temporaries();
  }
  ckpt_path_ = (fs::path(opt.out_dir) / "checkpoint.pt").string();
  log_path_ = (fs::path(opt.out_dir) / "log.csv").string();
  split_log_path_ = (fs::path(opt.out_dir) / "splits.csv").string();
  best_path_ = (fs::path(opt.out_dir) / "best.pt").string();
  validation_path_ = (fs::path(opt.out_dir) / "validation.csv").string();
  for (std::size_t i = 0; i < opt.validation.size(); ++i) {
    try {
      validate(opt.validation[i]);
    } catch (const std::exception& e) {
      throw std::invalid_argument("validation problem " + std::to_string(i) + ": " + e.what());
    }
  }
  const int threads = opt.threads > 0 ? opt.threads
                      : comm_.distributed() ? comm_.default_threads()  // the node's cores shared among its ranks
                                            : std::max(1, omp_get_num_procs());
  omp_set_num_threads(threads);
  // One LibTorch and one OpenBLAS thread for the networks: with two LibTorch threads a batch-512
  // TD3 update is 3-4x slower on the 2-core machine (atrs_bench_td3, docs/BENCHMARKS.md). Every
  // core steps environments, the learner thread's updates included: an update (~7 ms) is shorter
  // than a step of the environments (~20 ms), so a core reserved for it idled ~2/3 of the time
  // (measured on 2 cores: 320 episodes took 34.5 s with one environment thread, 21.6 s with two;
  // the results do not depend on the thread count, the logs are identical).
  set_network_threads(1);
  env_threads_ = threads;
  agent_ = std::make_unique<Td3Agent>(st_.td3, st_.seed, network_obs_dim(st_.env.observation));
  c_.action_rng = splitmix64_mix(st_.seed ^ 0xac710aULL);
  c_.sample_rng = splitmix64_mix(st_.seed ^ 0x5a3b1eULL);
  c_.ranks = comm_.size();
  if (opt.resume && role_ != Role::Actor) resume_from_checkpoint();
  action_rng_ = SplitMix64(c_.action_rng);
  sample_rng_ = SplitMix64(c_.sample_rng);
  compute_baseline();
  n_inst_ = static_cast<int>(problems.size());
  learn_start_ = static_cast<std::size_t>(std::max(st_.td3.batch_size, st_.td3.warmup_transitions));
  episodes_ = episodes_at_start_ = c_.episodes;
  next_log_ = (episodes_ / st_.log_every + 1) * st_.log_every;
  next_ckpt_ = (episodes_ / st_.checkpoint_every + 1) * st_.checkpoint_every;
  wall_before_ = c_.wall_time;
  owed_steps_ = c_.owed_steps;
  horizon_ = st_.schedule_episodes > 0 ? st_.schedule_episodes : st_.episodes;
  split_log_ = c_.split_log;
  slots_.resize(static_cast<std::size_t>(st_.parallel_envs));
  obs_before_.resize(slots_.size());
  actions_.resize(slots_.size());
  exploring_.assign(slots_.size(), 0);
  learner_.start([] { set_network_threads(1); });  // LibTorch's thread count is per thread too
  learner_.wait();
}

// Temporaries of a run that was killed mid-write (write_file_atomically names them FILE.tmp.*);
// the files themselves are whole, old or new.
void TrainingRun::clear_temporaries() const {
  for (const auto& entry : fs::directory_iterator(opt_.out_dir)) {
    const std::string name = entry.path().filename().string();
    for (const char* f : {"checkpoint.pt.tmp.", "log.csv.tmp.", "k_base.csv.tmp.", "splits.csv.tmp.", "best.pt.tmp.",
                          "validation.csv.tmp."})
      if (name.rfind(f, 0) == 0) {
        std::error_code ec;
        fs::remove(entry.path(), ec);
      }
  }
}

void TrainingRun::resume_from_checkpoint() {
  TrainSettings saved;
  auto ar = open_checkpoint(ckpt_path_, &saved);
  saved.env.solver.num_threads = 1;
  if (settings_json_for_compare(saved) != settings_json_for_compare(st_))
    throw std::invalid_argument("--resume: the settings differ from those of " + ckpt_path_ +
                                " (only 'episodes' may change)");
  load_checkpoint_state(ckpt_path_, ar, *agent_, buffer_, c_);
  if (c_.ranks != comm_.size() && opt_.on_message)
    opt_.on_message("resuming a run of " + std::to_string(c_.ranks) + " process(es) on " + std::to_string(comm_.size()) +
                    ": valid, but not the weights an uninterrupted run would give");
  c_.ranks = comm_.size();
}

// The fixed structure's run of every instance: k_base (observation and reward) and C_0.
void TrainingRun::compute_baseline() {
  const auto t_base = Clock::now();
  base_ = compute_k_base(problems_, st_.env);
  k_base_.resize(base_.size());
  for (std::size_t i = 0; i < base_.size(); ++i) k_base_[i] = base_[i].iterations;
  sum_.baseline_time = seconds_since(t_base);
  if (role_ == Role::Actor) return;
  std::ostringstream os;
  os << "instance,k_base,success\n";
  for (std::size_t i = 0; i < k_base_.size(); ++i) os << i << ',' << k_base_[i] << ',' << (base_[i].success ? 1 : 0) << '\n';
  write_text_file((fs::path(opt_.out_dir) / "k_base.csv").string(), os.str());
  // The validation chains' fixed structure, on this rank only (the learner validates).
  const auto t_val = Clock::now();
  validation_base_.assign(opt_.validation.size(), Outcome{st_.env.solver.max_iterations, false});
#pragma omp parallel for schedule(dynamic, 1)
  for (int i = 0; i < static_cast<int>(opt_.validation.size()); ++i)
    validation_base_[static_cast<std::size_t>(i)] = ResplitEnv(opt_.validation[static_cast<std::size_t>(i)], 0, st_.env).continue_without_splits();
  sum_.validation_time += seconds_since(t_val);
}

double TrainingRun::noise_std(int ep) const {
  const double f = horizon_ > 1 ? std::min(1.0, static_cast<double>(ep) / (horizon_ - 1)) : 1.0;
  return st_.td3.exploration_noise_start + f * (st_.td3.exploration_noise_end - st_.td3.exploration_noise_start);
}

double TrainingRun::explore_prob(int ep) const {
  const double f = horizon_ > 1 ? std::min(1.0, static_cast<double>(ep) / (horizon_ - 1)) : 1.0;
  return st_.credit.explore_start + f * (st_.credit.explore_end - st_.credit.explore_start);
}

// One round: the episodes up to the next multiple of round_episodes (or checkpoint, or the end).
// Rounds end at fixed episode counts, so an interrupted and resumed run makes the same rounds as
// an uninterrupted one.
int TrainingRun::round_end_after(int ep) const {
  return std::min({st_.episodes, (ep / st_.round_episodes + 1) * st_.round_episodes, static_cast<int>(next_ckpt_)});
}

void TrainingRun::save_all(const std::string& checkpoint_path) {
  c_.episodes = episodes_;
  c_.owed_steps = owed_steps_;
  c_.wall_time = wall_before_ + seconds_since(t_start_);
  c_.split_log = split_log_;
  if (st_.credit.counterfactual) write_text_file(split_log_path_, kSplitHeader + split_log_);
  if (!opt_.validation.empty()) write_text_file(validation_path_, kValidationHeader + c_.validation_log);
  c_.action_rng = action_rng_.state();
  c_.sample_rng = sample_rng_.state();
  write_checkpoint(checkpoint_path, st_, *agent_, buffer_, c_);
  if (checkpoint_path == ckpt_path_) sum_.checkpoint = ckpt_path_;
}

void TrainingRun::write_log() const { write_text_file(log_path_, std::string(kLogHeader) + "\n" + c_.log); }

void TrainingRun::flush_log_row() {
  if (batch_.episodes == 0) return;
  const LogBatch& b = batch_;
  const double n = b.episodes;
  char row[512];
  std::snprintf(row, sizeof row, "%d,%.3f,%d,%.4f,%.2f,%.2f,%.4f,%.4f,%.3f,%.6g,%.6g,%.4f,%zu,%.3f,%.3f\n", episodes_,
                wall_before_ + seconds_since(t_start_), b.episodes, b.successes / n, b.iterations / n, b.k_base / n,
                b.k_base > 0 ? b.iterations / b.k_base : 0.0, b.reward / n, b.splits / n,
                b.critic_updates ? b.critic_loss / b.critic_updates : 0.0,
                b.actor_updates ? b.actor_loss / b.actor_updates : 0.0, noise_std(episodes_), buffer_.size(),
                sum_.rollout_time, sum_.network_time);
  c_.log += row;
  write_log();
  if (opt_.progress) {
    TrainProgress p;
    p.episodes = episodes_;
    p.total = st_.episodes;
    p.success_rate = b.successes / n;
    p.iterations_mean = b.iterations / n;
    p.k_base_mean = b.k_base / n;
    p.reward_mean = b.reward / n;
    p.elapsed = wall_before_ + seconds_since(t_start_);
    const double rate = (episodes_ - episodes_at_start_) / std::max(1e-9, seconds_since(t_start_));
    p.eta = rate > 0 ? (st_.episodes - episodes_) / rate : 0.0;
    opt_.progress(p);
  }
  batch_ = LogBatch{};
}

// An episode that ended: into the log batch.
void TrainingRun::record_episode(const EpisodeStat& e) {
  batch_.episodes += 1;
  batch_.successes += e.success;
  batch_.iterations += e.iterations;
  batch_.k_base += k_base_[static_cast<std::size_t>(e.instance)];
  batch_.reward += e.ret;
  batch_.splits += e.splits;
  ++episodes_;
  if (episodes_ >= next_log_) {
    flush_log_row();
    while (next_log_ <= episodes_) next_log_ += st_.log_every;
  }
}

void TrainingRun::checkpoint_if_due() {
  if (episodes_ >= next_ckpt_ || episodes_ >= st_.episodes) {
    flush_log_row();
    // best.pt before checkpoint.pt: a run killed between the two resumes from the previous
    // checkpoint and validates this point again, with the same result.
    if (validate_actor()) save_all(best_path_);
    save_all(ckpt_path_);
    while (next_ckpt_ <= episodes_) next_ckpt_ += st_.checkpoint_every;
  }
}

// The current actor on the validation chains, greedily; true when its ratio is the lowest so far.
bool TrainingRun::validate_actor() {
  if (opt_.validation.empty()) return false;
  const auto t_val = Clock::now();
  const double fail = st_.credit.failure_factor * st_.env.solver.max_iterations;
  GreedyActor actor(*agent_);
  double cost = 0, base = 0, splits = 0;
  int solved = 0;
  for (std::size_t i = 0; i < opt_.validation.size(); ++i) {
    ResplitEnv env(opt_.validation[i], validation_base_[i].iterations, st_.env);
    const EpisodeResult r = run_episode(env, actor);
    cost += r.success ? r.iterations : fail;
    base += validation_base_[i].success ? validation_base_[i].iterations : fail;
    solved += r.success ? 1 : 0;
    splits += r.splits;
  }
  const double ratio = cost / base;
  const bool improved = ratio < lowest_validation(c_.validation_log).first;
  const auto n = static_cast<double>(opt_.validation.size());
  char row[160];
  // The ratio to the last bit: a resumed run compares with the rows it reads back.
  std::snprintf(row, sizeof row, "%d,%.17g,%.4f,%.3f,%d\n", episodes_, ratio, solved / n, splits / n, improved ? 1 : 0);
  c_.validation_log += row;
  sum_.validation_time += seconds_since(t_val);
  if (opt_.on_message) {
    char msg[200];
    std::snprintf(msg, sizeof msg, "validation at %d episodes: %.4f of the fixed structure's iterations%s", episodes_,
                  ratio, improved ? " (best so far: best.pt)" : "");
    opt_.on_message(msg);
  }
  return improved;
}

void TrainingRun::push(const Transition& t) {
  if (role_ == Role::Actor)
    outbox_transitions_.push_back(t);
  else
    buffer_.push(t);
}

// An episode that ends: logged (or, on an actor rank, sent), its slot freed.
void TrainingRun::finish_episode(Slot& s) {
  const Outcome o = s.env->outcome();
  const EpisodeStat e{s.episode, s.instance, o.iterations, s.splits, o.success ? 1 : 0, s.ret};
  s.env.reset();
  if (role_ == Role::Actor)
    outbox_episodes_.push_back(e);
  else
    record_episode(e);
}

// Once, when the warm-up buffer (the teacher's transitions) is full: clone the teacher. The TD3
// updates of the same step (or round) follow, so updates() > 0 from then on (and after a resume):
// no flag needed.
void TrainingRun::clone_teacher_once() {
  if (!st_.demo.enabled || agent_->updates() != 0) return;
  const auto t_bc = Clock::now();
  sum_.bc_loss = agent_->behaviour_clone(buffer_, st_.demo.bc_steps, st_.demo.bc_lr, sample_rng_);
  sum_.network_time += seconds_since(t_bc);
  if (opt_.on_message)
    opt_.on_message("behaviour cloning: " + std::to_string(st_.demo.bc_steps) + " steps on " +
                    std::to_string(buffer_.size()) + " teacher transitions, loss " + std::to_string(sum_.bc_loss));
}

// n TD3 updates on batches sampled from the buffer; their losses go to the log batch.
void TrainingRun::td3_updates(std::int64_t n) {
  const auto t_upd = Clock::now();
  for (std::int64_t u = 0; u < n; ++u) {
    const UpdateInfo ui =
        agent_->update(make_batch(buffer_, buffer_.sample_indices(static_cast<std::size_t>(st_.td3.batch_size), sample_rng_)));
    batch_.critic_loss += ui.critic_loss;
    batch_.critic_updates += 1;
    if (ui.actor_updated) {
      batch_.actor_loss += ui.actor_loss;
      batch_.actor_updates += 1;
    }
  }
  sum_.network_time += seconds_since(t_upd);
}

// Starts episodes in slot e until one needs a decision (true) or the round is all started.
bool TrainingRun::refill(int e, std::size_t& next_todo) {
  Slot& s = slots_[static_cast<std::size_t>(e)];
  while (next_todo < todo_.size()) {
    s.episode = todo_[next_todo++];
    s.instance = instance_of_episode(s.episode, n_inst_, st_.seed);
    s.env = std::make_unique<ResplitEnv>(problems_[s.instance], k_base_[s.instance], st_.env);
    s.ret = 0;
    s.splits = 0;
    s.error = nullptr;
    s.pending = false;
    s.explored = false;
    s.forks_left = st_.credit.explore_forks;
    s.fork.reset();
    s.continuation.reset();
    s.credit = SplitCredit(continuation_cost(base_[s.instance], st_.credit, st_.env.solver.max_iterations));
    if (!s.env->done()) return true;
    finish_episode(s);  // solved within its first interval, before any decision
  }
  return false;
}

// The rollout of episodes todo_ (global indices, in order), stepped in lockstep on parallel_envs
// slots; a slot whose episode ends starts the next one at once, so batches stay full. Solo: TD3
// updates run beside every step. Actor rank: no updates; transitions and finished episodes go to
// the outbox; the warm-up phase is the learner's word.
void TrainingRun::rollout() {
  std::size_t next_todo = 0;
  std::vector<int> active;
  for (int e = 0; e < st_.parallel_envs; ++e)
    if (refill(e, next_todo)) active.push_back(e);
  while (!active.empty()) {
    round_steps_ += static_cast<std::int64_t>(active.size());
    sum_.decision_steps += static_cast<std::int64_t>(active.size());
    std::fill(exploring_.begin(), exploring_.end(), 0);
    const double zeta = std::max(0.0, 1.0 - episodes_ / std::max(1.0, st_.guidance_decay_episodes));
    choose_actions(active, noise_std(episodes_));
    // TD3 updates (on the buffer as it was before this step) run on their own thread while the
    // environments advance, so the result does not depend on timing: the buffer is only appended
    // to after both finish.
    const bool learning = role_ == Role::Solo && buffer_.size() >= learn_start_;
    if (learning) {
      clone_teacher_once();
      learner_.start([this] { td3_updates(st_.td3.updates_per_step); });
    }
    step_environments(active, zeta);
    if (learning) learner_.wait();
    std::vector<int> still;
    for (int e : active) {
      Slot& s = slots_[static_cast<std::size_t>(e)];
      if (s.error) std::rethrow_exception(s.error);
      credit_step(e);
      s.splits += s.last.split ? 1 : 0;
      if (s.last.done) {
        finish_episode(s);
        if (refill(e, next_todo)) still.push_back(e);
      } else {
        still.push_back(e);
      }
    }
    active.swap(still);
  }
}

// The step's actions: batched inference over every agent of every running environment (or, in
// the warm-up, uniformly random actions or the teacher's, with exploration noise), then with
// probability p per step one random agent's forced split (counterfactual exploration).
void TrainingRun::choose_actions(const std::vector<int>& active, double sigma) {
  const CreditSettings& credit = st_.credit;
  const auto t_net = Clock::now();
  std::int64_t total = 0;
  for (int e : active) total += slots_[e].env->num_segments();
  random_phase_ = fixed_random_phase_ ? *fixed_random_phase_ : buffer_.size() < learn_start_;
  torch::Tensor out;
  if (!random_phase_) {
    torch::Tensor obs = torch::empty({total, kObsDim});
    float* p = obs.data_ptr<float>();
    for (int e : active)
      for (const Observation& o : slots_[e].env->observations()) p = std::copy(o.begin(), o.end(), p);
    out = agent_->act(obs).contiguous();
  }
  std::int64_t row = 0;
  for (int e : active) {
    obs_before_[e] = slots_[e].env->observations();
    actions_[e].resize(obs_before_[e].size());
    const std::vector<Action> demo =
        random_phase_ && st_.demo.enabled ? teacher_.act(obs_before_[e]) : std::vector<Action>();
    for (std::size_t j = 0; j < actions_[e].size(); ++j) {
      Action& a = actions_[e][j];
      for (int d = 0; d < kActDim; ++d) {
        const double v = !random_phase_     ? out.data_ptr<float>()[row * kActDim + d] + sigma * action_rng_.normal()
                         : st_.demo.enabled ? demo[j][static_cast<std::size_t>(d)] + sigma * action_rng_.normal()
                                            : action_rng_.uniform(-1.0, 1.0);
        a[d] = static_cast<float>(std::clamp(v, -1.0, 1.0));
      }
      if (credit.counterfactual && random_phase_ && !st_.demo.enabled) a[kActGate] = -1.0f;  // no bids: splits come from exploration
      ++row;
    }
    Slot& se = slots_[static_cast<std::size_t>(e)];
    se.fork.reset();
    // With explore_forks, the exploratory split is made on a copy of the environment while the
    // episode has not split yet (so that C_{k-1} = C_0 is known); otherwise in the episode.
    const bool can_explore = credit.explore_forks > 0 ? se.forks_left > 0 && se.splits == 0 && !se.pending : !se.explored;
    if (credit.counterfactual && can_explore && !actions_[e].empty() &&
        action_rng_.uniform01() < (random_phase_ ? credit.explore_warmup : explore_prob(episodes_))) {
      const std::size_t j = static_cast<std::size_t>(action_rng_.below(actions_[e].size()));
      Action forked = actions_[e][j];
      Action& a = credit.explore_forks > 0 ? forked : actions_[e][j];
      if (credit.explore_forks > 0) {
        --se.forks_left;
      } else {  // in the episode: once per episode
        se.explored = true;
        exploring_[static_cast<std::size_t>(e)] = 1;
      }
      a[kActGate] = 1.0f;
      if (action_rng_.uniform01() < credit.explore_neutral) {
        // The oracle's family (docs/BENCHMARKS.md): arc-length midpoint, neutral time ratio, eta in
        // {0, 0.15, 0.3}.
        a[kActRatio] = a[kActBias] = 0.0f;
        a[kActInflation] = std::array<float, 3>{-1.0f, 0.5f, 1.0f}[action_rng_.below(3)];
      } else {
        for (int d = 1; d < kActDim; ++d) a[d] = static_cast<float>(action_rng_.uniform(-1.0, 1.0));
      }
      if (credit.explore_forks > 0) se.fork = std::make_pair(static_cast<int>(j), forked);
    }
  }
  sum_.network_time += seconds_since(t_net);
}

// Every active environment's step, in parallel (each writes only its slot).
void TrainingRun::step_environments(const std::vector<int>& active, double zeta) {
  const auto t_roll = Clock::now();
#pragma omp parallel for schedule(dynamic, 1) num_threads(env_threads_)
  for (int k = 0; k < static_cast<int>(active.size()); ++k) {
    Slot& s = slots_[active[k]];
    try {
      // A second split makes the pending one's continuation C_k observable only on a copy.
      if (st_.credit.counterfactual && s.pending && s.env->elected(actions_[active[k]]))
        s.continuation = s.env->continue_without_splits();
      s.fork_t.reset();
      if (s.fork) fork_split(s, zeta);
      s.last = s.env->step(actions_[active[k]], zeta);
    } catch (...) {
      s.error = std::current_exception();
    }
  }
  sum_.rollout_time += seconds_since(t_roll);
}

// Counterfactual exploration: the slot's forced split made on a copy of its environment, run to
// the end without further splits and credited against C_0.
void TrainingRun::fork_split(Slot& s, double zeta) {
  ResplitEnv copy(*s.env);
  std::vector<Action> only(static_cast<std::size_t>(copy.num_segments()), kNoSplitAction);
  only[static_cast<std::size_t>(s.fork->first)] = s.fork->second;
  if (!copy.elected(only)) return;
  const StepResult fr = copy.step(only, zeta);
  const Outcome o = copy.continue_without_splits();
  Transition t;
  t.obs = s.env->observations()[static_cast<std::size_t>(s.fork->first)];
  t.action = s.fork->second;
  t.next_obs = t.obs;
  t.done = true;
  const double c = continuation_cost(o, st_.credit, st_.env.solver.max_iterations);
  t.reward = static_cast<float>(s.credit.credit_fork(c, fr.split_reward, st_.credit));
  s.fork_t = t;
  const SplitParams sp = decode_action(t.action);
  char row[256];
  std::snprintf(row, sizeof row, "%d,%d,%d,%d,%d,%.3f,%.3f,%.3f,2,%.4f,%.4f,%.0f,%d\n", episodes_, s.instance,
                s.fork->first, s.env->num_segments(), s.env->iterations(), sp.spatial_ratio, sp.time_offset,
                sp.inflation, (s.credit.c0() - c) / s.credit.c0(), fr.split_reward, c, o.success ? 1 : 0);
  s.fork_row = row;
}

// The step's transitions into the buffer. Counterfactual credit: a split waits until its
// continuation's cost is known (the next split's copy, or the episode's end) and is credited by
// SplitCredit; a step without a split is kept with probability keep_no_split / agents at reward 0.
// Otherwise the environment's own per-agent rewards.
void TrainingRun::credit_step(int e) {
  Slot& s = slots_[static_cast<std::size_t>(e)];
  const CreditSettings& credit = st_.credit;
  const StepResult& r = s.last;
  const auto& next = s.env->observations();
  const std::vector<Observation>& before = obs_before_[e];
  if (!credit.counterfactual) {
    double mean_r = 0;
    for (std::size_t j = 0; j < before.size(); ++j) {
      Transition t;
      t.obs = before[j];
      t.action = actions_[e][j];
      t.reward = r.rewards[j];
      t.next_obs = next[static_cast<std::size_t>(r.next_index[j])];
      t.done = r.done;
      push(t);
      mean_r += r.rewards[j];
    }
    s.ret += mean_r / static_cast<double>(before.size());
    return;
  }
  auto finalize = [&](const Outcome& o) {
    const double c = continuation_cost(o, credit, st_.env.solver.max_iterations);
    const double saving = s.credit.saving(c);
    s.pending_t.reward = static_cast<float>(s.credit.credit(c, s.pending_r_act, credit));
    char tail[96];
    std::snprintf(tail, sizeof tail, ",%.4f,%.4f,%.0f,%d\n", saving, s.pending_r_act, c, o.success ? 1 : 0);
    split_log_ += s.pending_row + tail;
    s.ret += s.pending_t.reward;
    push(s.pending_t);
    s.pending = false;
  };
  if (s.fork_t) {
    push(*s.fork_t);
    split_log_ += s.fork_row;
  }
  if (s.pending && s.continuation) finalize(*s.continuation);
  s.continuation.reset();
  for (std::size_t j = 0; j < before.size(); ++j) {
    Transition t;
    t.obs = before[j];
    t.action = actions_[e][j];
    t.next_obs = next[static_cast<std::size_t>(r.next_index[j])];
    t.done = true;
    if (r.split && static_cast<int>(j) == *r.split) {
      s.pending = true;
      s.pending_t = t;
      s.pending_r_act = r.split_reward;
      const SplitParams sp = decode_action(t.action);
      char row[160];
      std::snprintf(row, sizeof row, "%d,%d,%zu,%zu,%d,%.3f,%.3f,%.3f,%d", episodes_, s.instance, j, before.size(),
                    s.env->iterations() - st_.env.decision_interval, sp.spatial_ratio, sp.time_offset, sp.inflation,
                    exploring_[static_cast<std::size_t>(e)] ? 1 : 0);
      s.pending_row = row;
    } else if (!(t.action[0] > st_.env.gate_threshold) &&
               action_rng_.uniform01() < credit.keep_no_split / static_cast<double>(before.size())) {
      push(t);  // reward 0: not splitting changes nothing
    }
  }
  if (r.done && s.pending) finalize(s.env->outcome());
}

void TrainingRun::solo_loop() {
  while (episodes_ < st_.episodes) {
    if (opt_.interrupt && opt_.interrupt->load()) {
      sum_.interrupted = true;
      break;
    }
    const int round_end = round_end_after(episodes_);
    todo_.clear();
    for (int k = episodes_; k < round_end; ++k) todo_.push_back(k);
    rollout();
    checkpoint_if_due();
  }
}

// Per round: the actor's weights out; the updates owed by the previous round (updates_per_step
// per parallel_envs decision steps, on the buffer as it stood at the round's start) while the
// actor ranks step their episodes; their transitions in, in rank order; the log in episode order.
void TrainingRun::learner_loop() {
  for (;;) {
    const bool stop = episodes_ >= st_.episodes || (opt_.interrupt && opt_.interrupt->load());
    sum_.interrupted = stop && episodes_ < st_.episodes;
    RoundControl ctl;
    ctl.stop = stop ? 1 : 0;
    ctl.round_start = episodes_;
    ctl.round_end = stop ? episodes_ : round_end_after(episodes_);
    ctl.random_phase = buffer_.size() < learn_start_ ? 1 : 0;
    Packer word;
    word.put(ctl);
    word.put_string(ctl.random_phase || stop ? std::string() : actor_weights(agent_->actor()));
    comm_.broadcast(word.bytes);
    if (stop) break;
    if (buffer_.size() >= learn_start_) {
      clone_teacher_once();
      td3_updates(owed_steps_ * st_.td3.updates_per_step);
    }
    const auto shares = comm_.gather(std::string());
    std::vector<EpisodeStat> finished;
    std::int64_t env_steps = 0;
    for (int r = 1; r < comm_.size(); ++r) {
      Unpacker u{shares[static_cast<std::size_t>(r)]};
      if (u.get<int>() != 0)
        throw std::runtime_error("train: rank " + std::to_string(r) + " of " + std::to_string(comm_.size()) +
                                 " failed (" + u.get_string() + "); the last checkpoint is " + ckpt_path_);
      for (const Transition& t : u.get_vector<Transition>()) buffer_.push(t);
      const auto eps = u.get_vector<EpisodeStat>();
      finished.insert(finished.end(), eps.begin(), eps.end());
      split_log_ += u.get_string();
      const auto steps = u.get<std::int64_t>();
      env_steps += steps;
      sum_.decision_steps += steps;
      sum_.rollout_time += u.get<double>();
      sum_.network_time += u.get<double>();
    }
    std::sort(finished.begin(), finished.end(),
              [](const EpisodeStat& a, const EpisodeStat& b) { return a.episode < b.episode; });
    if (static_cast<int>(finished.size()) != ctl.round_end - ctl.round_start)
      throw std::runtime_error("train: the actor ranks returned " + std::to_string(finished.size()) +
                               " episodes of a round of " + std::to_string(ctl.round_end - ctl.round_start));
    for (const EpisodeStat& e : finished) record_episode(e);
    // The next round's updates: one per parallel_envs decision steps (a full lockstep step of one
    // process), so the update-to-data ratio is the single process's whatever the ranks.
    owed_steps_ = (env_steps + st_.parallel_envs - 1) / st_.parallel_envs;
    checkpoint_if_due();
  }
}

// Actor rank: rounds as the learner says, with its weights; episodes (k - round_start) % actors ==
// this actor's index; its generator a function of (seed, round, rank).
void TrainingRun::actor_loop() {
  const int actors = comm_.size() - 1, me = comm_.rank() - 1;
  for (;;) {
    const std::string msg = comm_.broadcast(std::string());
    Unpacker u{msg};
    const auto ctl = u.get<RoundControl>();
    const std::string weights = u.get_string();
    if (ctl.stop) break;
    Packer out;
    try {
      dist::fault_point("train");
      if (!weights.empty()) load_actor_weights(agent_->actor(), weights);
      todo_.clear();
      for (int k = ctl.round_start; k < ctl.round_end; ++k)
        if ((k - ctl.round_start) % actors == me) todo_.push_back(k);
      fixed_random_phase_ = ctl.random_phase != 0;
      episodes_ = ctl.round_start;  // noise, guidance and exploration schedules: the round's start
      action_rng_ = SplitMix64(actor_rng_state(st_.seed, ctl.round_start, comm_.rank()));
      outbox_transitions_.clear();
      outbox_episodes_.clear();
      split_log_.clear();
      round_steps_ = 0;
      const double roll0 = sum_.rollout_time, net0 = sum_.network_time;
      rollout();
      out.put<int>(0);
      out.put_vector(outbox_transitions_);
      out.put_vector(outbox_episodes_);
      out.put_string(split_log_);
      out.put(round_steps_);
      out.put(sum_.rollout_time - roll0);
      out.put(sum_.network_time - net0);
    } catch (const std::exception& e) {
      out = Packer{};
      out.put<int>(1);
      out.put_string(e.what());
    }
    comm_.gather(out.bytes);
  }
}

TrainSummary TrainingRun::finish() {
  sum_.episodes = episodes_;
  sum_.wall_time = seconds_since(t_start_);
  if (role_ == Role::Actor) return sum_;  // the learner writes every file
  if (sum_.interrupted) {
    flush_log_row();
    save_all(ckpt_path_);
  }
  if (!c_.validation_log.empty())
    std::tie(sum_.validation_best, sum_.validation_best_episodes) = lowest_validation(c_.validation_log);
  if (c_.log.empty()) write_log();
  sum_.updates = agent_->updates();
  sum_.wall_time = seconds_since(t_start_);
  return sum_;
}

}  // namespace

TrainSummary train(const TrainSettings& settings, const std::vector<Problem>& problems, const TrainOptions& opt) {
  TrainingRun run(settings, problems, opt);
  switch (run.role()) {
    case Role::Solo: run.solo_loop(); break;
    case Role::Learner: run.learner_loop(); break;
    case Role::Actor: run.actor_loop(); break;
  }
  return run.finish();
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
