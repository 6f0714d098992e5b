// Counterfactual credit (rl/include/atrs/rl/credit.hpp) against its closed form: the cost of a
// continuation, each split's reward, the telescoping sum over an episode, the fork's reference.
#include <catch2/catch.hpp>

#include "atrs/rl/credit.hpp"

using namespace atrs::rl;

TEST_CASE("continuation cost: iterations when solved, failure_factor x the cap otherwise", "[rl][credit]") {
  CreditSettings c;
  c.failure_factor = 1.5;
  CHECK(continuation_cost({240, true}, c, 2000) == 240.0);
  CHECK(continuation_cost({2000, false}, c, 2000) == 3000.0);
  CHECK(continuation_cost({17, false}, c, 400) == 600.0);  // a failure costs the same however it ended
}

TEST_CASE("split credit: r_k = saving (C_{k-1} - C_k) / C_0 + r_act, telescoping over the episode", "[rl][credit]") {
  CreditSettings c;
  c.saving = 2.0;
  SplitCredit credit(200.0);
  CHECK(credit.c0() == 200.0);
  CHECK(credit.previous() == 200.0);
  const double costs[] = {150.0, 120.0, 130.0};  // the third split costs more than not making it
  const double r_act[] = {-0.01, -0.02, -0.03};
  double sum_saving = 0, prev = 200.0;
  for (int k = 0; k < 3; ++k) {
    CHECK(credit.saving(costs[k]) == Approx((prev - costs[k]) / 200.0));
    const double r = credit.credit(costs[k], r_act[k], c);
    CHECK(r == Approx(2.0 * (prev - costs[k]) / 200.0 + r_act[k]));
    CHECK(credit.previous() == costs[k]);
    sum_saving += r - r_act[k];
    prev = costs[k];
  }
  CHECK(sum_saving == Approx(2.0 * (200.0 - 130.0) / 200.0));  // saving (C_0 - C_final) / C_0
}

TEST_CASE("split credit: a fork is credited against C_0 and leaves the reference alone", "[rl][credit]") {
  CreditSettings c;
  SplitCredit credit(100.0);
  credit.credit(80.0, 0.0, c);  // one split made: C_1 = 80
  CHECK(credit.credit_fork(60.0, 0.5, c) == Approx((100.0 - 60.0) / 100.0 + 0.5));
  CHECK(credit.previous() == 80.0);
  CHECK(credit.credit(70.0, 0.0, c) == Approx((80.0 - 70.0) / 100.0));
}

TEST_CASE("split credit: C_0 is floored at 1 (a fixed structure solved at once)", "[rl][credit]") {
  CreditSettings c;
  const SplitCredit zero(0.0);
  CHECK(zero.c0() == 1.0);
  CHECK(zero.credit_fork(5.0, 0.0, c) == Approx(-4.0));
}
