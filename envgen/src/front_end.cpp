#include "atrs/envgen/front_end.hpp"

#include <stdexcept>

namespace atrs::envgen {

void FrontEndSettings::validate(const std::string& prefix) const {
  const auto bad = [&](const char* f, const char* why) { throw std::invalid_argument(prefix + "." + f + ": " + why); };
  if (!(max_piece_length > 0)) bad("max_piece_length", "must be positive");
  if (!(min_piece_length >= 0 && min_piece_length < max_piece_length))
    bad("min_piece_length", "must be in [0, max_piece_length)");
  duration_floor.validate(prefix + ".duration_floor");
  if (!(speed_factor > 0 && speed_factor <= 1)) bad("speed_factor", "must be in (0, 1]");
  if (!(accel_factor > 0 && accel_factor <= 1)) bad("accel_factor", "must be in (0, 1]");
  if (!(limits.v_max > 0 && limits.a_max > 0)) bad("limits", "v_max and a_max must be positive");
  if (!(astar.heuristic_weight >= 1)) bad("astar.heuristic_weight", "must be >= 1");
  if (!(corridor.box_margin > 0)) bad("corridor.box_margin", "must be positive");
}

}  // namespace atrs::envgen
