#pragma once
// Synthetic corridor chains for tests and benchmarks: random zig-zag waypoints with an oriented
// box corridor around every piece. Independent of envgen (maps come with atrs_envgen).

#include <cstdint>

#include "atrs/solver/problem.hpp"

namespace atrs::testing {

struct ChainOptions {
  int segments = 10;            ///< N
  double piece_length = 4.0;    ///< mean waypoint spacing (m)
  double length_jitter = 0.3;   ///< spacing varies by +- this fraction
  double turn_angle = 0.8;      ///< max heading change per waypoint (rad)
  double climb = 0.15;          ///< max vertical slope of a piece
  double half_width = 0.6;      ///< corridor half-width across the piece (m)
  double end_margin = 0.6;      ///< corridor extends this far past both knots (m)
  double speed = 2.0;           ///< nominal speed for initial durations (m/s)
  Limits limits{3.0, 5.0};
  std::uint64_t seed = 1;
};

/// Deterministic for a given options.seed (own PRNG, no std::distribution).
Problem make_chain(const ChainOptions& opt);

/// Same chain but corridors so wide and limits so loose that no constraint can be active.
Problem make_unconstrained_chain(const ChainOptions& opt);

}  // namespace atrs::testing
