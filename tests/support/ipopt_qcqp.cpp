// Dense convex QCQP through Ipopt (see ipopt_qcqp.hpp).
#include "support/ipopt_qcqp.hpp"

#include <coin/IpIpoptApplication.hpp>
#include <coin/IpTNLP.hpp>

namespace atrs::testing {
namespace {

using Ipopt::Index;
using Ipopt::Number;

class QcqpNlp : public Ipopt::TNLP {
 public:
  QcqpNlp(const Qcqp& p, QcqpResult& out) : p_(p), out_(out), n_(static_cast<int>(p.x0.size())) {}

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag, IndexStyleEnum& style) override {
    n = n_;
    m = static_cast<Index>(p_.A.rows() + p_.balls.size());
    nnz_jac_g = m * n_;
    nnz_h_lag = n_ * (n_ + 1) / 2;
    style = C_STYLE;
    return true;
  }
  bool get_bounds_info(Index n, Number* xl, Number* xu, Index m, Number* gl, Number* gu) override {
    for (Index i = 0; i < n; ++i) xl[i] = -2e19, xu[i] = 2e19;
    for (Index r = 0; r < m; ++r) gl[r] = -2e19;
    for (Index r = 0; r < p_.A.rows(); ++r) gu[r] = p_.b(r);
    for (size_t c = 0; c < p_.balls.size(); ++c) gu[p_.A.rows() + static_cast<Index>(c)] = p_.balls[c].radius * p_.balls[c].radius;
    return true;
  }
  bool get_starting_point(Index n, bool, Number* x, bool, Number*, Number*, Index, bool, Number*) override {
    for (Index i = 0; i < n; ++i) x[i] = 0.0;
    return true;
  }
  bool eval_f(Index, const Number* x, bool, Number& f) override {
    const Eigen::VectorXd d = Eigen::Map<const Eigen::VectorXd>(x, n_) - p_.x0;
    f = 0.5 * d.dot(p_.P * d);
    return true;
  }
  bool eval_grad_f(Index, const Number* x, bool, Number* g) override {
    Eigen::Map<Eigen::VectorXd>(g, n_) = p_.P * (Eigen::Map<const Eigen::VectorXd>(x, n_) - p_.x0);
    return true;
  }
  bool eval_g(Index, const Number* x, bool, Index, Number* g) override {
    const Eigen::Map<const Eigen::VectorXd> X(x, n_);
    const Eigen::Index m = p_.A.rows();
    if (m) Eigen::Map<Eigen::VectorXd>(g, m) = p_.A * X;
    for (size_t c = 0; c < p_.balls.size(); ++c) g[m + static_cast<Eigen::Index>(c)] = (p_.balls[c].U * X + p_.balls[c].f).squaredNorm();
    return true;
  }
  bool eval_jac_g(Index, const Number* x, bool, Index m, Index, Index* iRow, Index* jCol, Number* values) override {
    if (!values) {
      for (Index r = 0, k = 0; r < m; ++r)
        for (Index j = 0; j < n_; ++j, ++k) iRow[k] = r, jCol[k] = j;
      return true;
    }
    const Eigen::Map<const Eigen::VectorXd> X(x, n_);
    for (Index r = 0; r < p_.A.rows(); ++r)
      for (Index j = 0; j < n_; ++j) values[r * n_ + j] = p_.A(r, j);
    for (size_t c = 0; c < p_.balls.size(); ++c) {
      const Eigen::VectorXd g = 2.0 * p_.balls[c].U.transpose() * (p_.balls[c].U * X + p_.balls[c].f);
      for (Index j = 0; j < n_; ++j) values[(p_.A.rows() + static_cast<Index>(c)) * n_ + j] = g(j);
    }
    return true;
  }
  bool eval_h(Index, const Number*, bool, Number obj_factor, Index, const Number* lambda, bool, Index, Index* iRow,
              Index* jCol, Number* values) override {
    if (!values) {
      for (Index i = 0, k = 0; i < n_; ++i)
        for (Index j = 0; j <= i; ++j, ++k) iRow[k] = i, jCol[k] = j;
      return true;
    }
    Eigen::MatrixXd H = obj_factor * p_.P;
    for (size_t c = 0; c < p_.balls.size(); ++c)
      H += 2.0 * lambda[p_.A.rows() + static_cast<Index>(c)] * p_.balls[c].U.transpose() * p_.balls[c].U;
    for (Index i = 0, k = 0; i < n_; ++i)
      for (Index j = 0; j <= i; ++j, ++k) values[k] = H(i, j);
    return true;
  }
  void finalize_solution(Ipopt::SolverReturn status, Index, const Number* x, const Number*, const Number*, Index m,
                         const Number*, const Number* lambda, Number obj, const Ipopt::IpoptData*,
                         Ipopt::IpoptCalculatedQuantities*) override {
    out_.ok = status == Ipopt::SUCCESS;
    out_.x = Eigen::Map<const Eigen::VectorXd>(x, n_);
    out_.objective = obj;
    out_.row_multipliers = Eigen::Map<const Eigen::VectorXd>(lambda, p_.A.rows());
    out_.ball_multipliers = Eigen::Map<const Eigen::VectorXd>(lambda + p_.A.rows(), m - p_.A.rows());
  }

 private:
  const Qcqp& p_;
  QcqpResult& out_;
  int n_;
};

}  // namespace

QcqpResult solve_qcqp_with_ipopt(const Qcqp& problem, double tol) {
  QcqpResult out;
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
  app->Options()->SetNumericValue("tol", tol);
  app->Options()->SetIntegerValue("print_level", 0);
  app->Options()->SetStringValue("sb", "yes");
  app->Options()->SetNumericValue("bound_relax_factor", 0.0);
  app->Options()->SetIntegerValue("max_iter", 500);
  if (app->Initialize() != Ipopt::Solve_Succeeded) {
    out.status = "initialize failed";
    return out;
  }
  Ipopt::SmartPtr<Ipopt::TNLP> nlp = new QcqpNlp(problem, out);
  const Ipopt::ApplicationReturnStatus st = app->OptimizeTNLP(nlp);
  out.status = st == Ipopt::Solve_Succeeded ? "Solve_Succeeded" : "status " + std::to_string(static_cast<int>(st));
  return out;
}

}  // namespace atrs::testing
