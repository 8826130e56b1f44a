// The "ceres" least-squares backend: a thin extern "C" shim around Ceres Solver. All residuals
// live in one residual block over one parameter block, which keeps Ceres' per-block
// bookkeeping (the per-solve overhead that matters for the 3-parameter, 1e3..1e5 residual
// fits) to a single block. Nothing is printed; every exception is caught at this boundary.
#include "deapfit/lsq.h"
#include "internal.h"
#include "lsq_backend.h"

#include <ceres/ceres.h>
#include <ceres/covariance.h>
#include <ceres/manifold.h>
#include <Eigen/Eigenvalues>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace {

// Shared by the cost function and the abort callback of one solve.
struct CeresContext {
  const deap_lsq_problem *problem;
  deap_jacobian_kind jacobian;
  std::vector<double> fd_work;     // finite-difference scratch
  int fd_evals = 0;
  bool stop = false;               // a fatal evaluation happened: abort at the next callback
  int callback_rc = 0;             // first nonzero value a user callback returned
  const char *callback = nullptr;  // which callback
  const char *nonfinite = nullptr; // "residuals are" or "Jacobian is" when those were not finite
  bool nonfinite_at_start = false; // ... at the start (before the first iteration callback)
  int callbacks = 0;               // iteration callbacks run so far (the first follows iteration 0)
  double ftol = 0.0;
  bool ftol_met = false;
  char ftol_message[128] = "";
};

// Ceres LOG(ERROR)s whenever an evaluation that must succeed (the start point, the Jacobian at
// an accepted point) returns false, and glog then writes to stderr. So a fatal evaluation
// returns true with zeros, records why, and the iteration callback aborts the solve; only a
// non-finite trial cost returns false, which Ceres silently treats as a rejected step.
class CallbackCost final : public ceres::CostFunction {
 public:
  explicit CallbackCost(CeresContext *ctx) : ctx_(ctx) {
    set_num_residuals(static_cast<int>(ctx->problem->n_residuals));
    mutable_parameter_block_sizes()->push_back(static_cast<int32_t>(ctx->problem->n_params));
  }

  bool Evaluate(double const *const *parameters, double *residuals,
                double **jacobians) const override {
    const deap_lsq_problem *pb = ctx_->problem;
    const double *x = parameters[0];
    const size_t n = pb->n_residuals, p = pb->n_params;
    double *J = jacobians ? jacobians[0] : nullptr;
    if (ctx_->stop) return Neutral(residuals, J);
    int rc;
    if (J && ctx_->jacobian == DEAP_JAC_ANALYTIC) {
      rc = pb->jacobian(x, residuals, J, pb->user_data);
      if (rc) return Fatal(residuals, J, rc, "jacobian");
    } else {
      rc = pb->residual(x, residuals, pb->user_data);
      if (rc) return Fatal(residuals, J, rc, "residual");
      if (J) {
        rc = deap__lsq_numeric_jacobian(pb, ctx_->jacobian, x, residuals, J,
                                       ctx_->fd_work.data(), &ctx_->fd_evals);
        if (rc) return Fatal(residuals, J, rc, "residual");
      }
    }
    if (!deap__all_finite(residuals, n)) {
      if (!J) return false;
      ctx_->nonfinite = "residuals are";
      ctx_->nonfinite_at_start = ctx_->callbacks == 0;
      return Fatal(residuals, J, 0, nullptr);
    }
    if (J && !deap__all_finite(J, n * p)) {
      ctx_->nonfinite = "Jacobian is";
      ctx_->nonfinite_at_start = ctx_->callbacks == 0;
      return Fatal(residuals, J, 0, nullptr);
    }
    return true;
  }

 private:
  bool Neutral(double *residuals, double *J) const {
    const size_t n = ctx_->problem->n_residuals, p = ctx_->problem->n_params;
    std::memset(residuals, 0, n * sizeof *residuals);
    if (J) std::memset(J, 0, n * p * sizeof *J);
    return true;
  }
  bool Fatal(double *residuals, double *J, int rc, const char *which) const {
    if (rc && !ctx_->callback_rc) {
      ctx_->callback_rc = rc;
      ctx_->callback = which;
    }
    ctx_->stop = true;
    return Neutral(residuals, J);
  }
  CeresContext *ctx_;
};

// Runs after every iteration: aborts after a fatal evaluation, and applies the ftol test.
// Ceres' own function_tolerance test discards the step that met it, which on ill-conditioned
// problems leaves the result ~1e-10 short of the optimum; testing here, after the step was
// accepted, keeps it (and matches the gsl backend's loop).
class Monitor final : public ceres::IterationCallback {
 public:
  explicit Monitor(CeresContext *ctx) : ctx_(ctx) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary &it) override {
    ctx_->callbacks++;
    if (ctx_->stop) return ceres::SOLVER_ABORT;
    if (it.iteration > 0) {
      // Only accepted steps count: a rejected candidate on an ill-conditioned problem can
      // raise the cost by less than ftol while x is still ~1e-10 off the optimum.
      const double before = it.cost + it.cost_change;
      if (it.step_is_successful && it.cost_change <= ctx_->ftol * before) {
        ctx_->ftol_met = true;
        std::snprintf(ctx_->ftol_message, sizeof ctx_->ftol_message,
                      "small relative cost decrease (ftol): %.3g <= %.3g",
                      before > 0.0 ? it.cost_change / before : 0.0, ctx_->ftol);
        return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
      }
    }
    return ceres::SOLVER_CONTINUE;
  }

 private:
  CeresContext *ctx_;
};

// (J^T J)^-1 through ceres::Covariance. With null_space_rank = 0 a rank-deficient J makes
// Ceres LOG(ERROR); null_space_rank = -1 instead zeroes the eigen-directions below the
// threshold without a word, and the rank deficiency is detected here from the result: the
// kept directions have eigenvalue ratios >= the threshold, a dropped one is zero to roundoff.
void Covariance(ceres::Problem *problem, double *x, size_t p, double *out, deap_lsq_summary *s) {
  ceres::Covariance::Options copt;
  copt.algorithm_type = ceres::DENSE_SVD;
  copt.min_reciprocal_condition_number = DEAP_LSQ_COV_MIN_RCOND_JTJ;
  copt.null_space_rank = -1;
  copt.num_threads = 1;
  copt.apply_loss_function = false;
  ceres::Covariance covariance(copt);
  std::vector<std::pair<const double *, const double *>> blocks{{x, x}};
  if (!covariance.Compute(blocks, problem)) return;
  if (!covariance.GetCovarianceBlock(x, x, out)) return;
  if (!deap__all_finite(out, p * p)) return;
  Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> C(
      out, static_cast<Eigen::Index>(p), static_cast<Eigen::Index>(p));
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(C, Eigen::EigenvaluesOnly);
  if (eig.info() != Eigen::Success) return;
  const double lo = eig.eigenvalues().minCoeff(), hi = eig.eigenvalues().maxCoeff();
  if (!(hi > 0.0) || !(lo >= DEAP_LSQ_COV_MIN_RCOND_JTJ * hi)) return;
  s->covariance_ok = 1;
}

// Turns a finished Ceres run into a status; the context's record of a fatal evaluation wins
// over Ceres' own message (which then only says the user callback aborted).
int RunStatus(const CeresContext &ctx, const ceres::Solver::Summary &summary, deap_error *err) {
  if (ctx.callback_rc)
    return DEAP_FAIL(err, DEAP_ESOLVER, "lsq ceres: %s callback returned %d", ctx.callback,
                     ctx.callback_rc);
  if (ctx.nonfinite)
    return DEAP_FAIL(err, DEAP_ESOLVER, "lsq ceres: %s not finite at %s", ctx.nonfinite,
                     ctx.nonfinite_at_start ? "the initial point" : "an accepted point");
  if (summary.termination_type == ceres::FAILURE ||
      summary.termination_type == ceres::USER_FAILURE)
    return DEAP_FAIL(err, DEAP_ESOLVER, "lsq ceres: %s", summary.message.c_str());
  return DEAP_OK;
}

void Accumulate(const CeresContext &ctx, const ceres::Solver::Summary &summary,
                deap_lsq_summary *s) {
  s->iterations += summary.num_successful_steps + summary.num_unsuccessful_steps;
  s->n_residual_evals += summary.num_residual_evaluations;
  s->n_jacobian_evals += summary.num_jacobian_evaluations;
  s->final_cost = summary.final_cost;  // Ceres' cost is already 1/2 |r|^2
  const bool by_ftol = summary.termination_type == ceres::USER_SUCCESS && ctx.ftol_met;
  s->converged = summary.termination_type == ceres::CONVERGENCE || by_ftol;
  deap__strlcpy(s->termination, by_ftol ? ctx.ftol_message : summary.message.c_str(),
               sizeof s->termination);
}

// Ceres' default initial radius (1e4) damps the first Gauss-Newton steps so strongly that
// on ill-conditioned problems (Yeoh's powers of I1-3) the relative cost change falls below
// ftol while the poorly determined directions are still ~1e-10 off. Starting nearly
// undamped costs a few cheap rejected steps on hard problems instead.
constexpr double kInitialTrustRegionRadius = 1e12;

// Consecutive invalid (non-finite) trial steps Ceres tolerates: each halves the radius or
// more, so 30 shrink it by at least 2^30 before giving up.
constexpr int kMaxInvalidSteps = 30;

int Solve(const deap_lsq_problem *pb, const deap_lsq_options *opt, double *x,
          deap_lsq_summary *s, deap_error *err) {
  const size_t p = pb->n_params;
  CeresContext ctx;
  ctx.problem = pb;
  ctx.jacobian = opt->jacobian;
  if (opt->jacobian != DEAP_JAC_ANALYTIC) ctx.fd_work.resize(deap__lsq_numeric_work_size(pb));

  // Cost function and manifold live on this stack frame; the problem must not delete them.
  CallbackCost cost(&ctx);
  ceres::Problem::Options popt;
  popt.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  popt.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  popt.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(popt);
  problem.AddResidualBlock(&cost, nullptr, x);
  bool bounded = false;
  std::vector<double> lower(p, -HUGE_VAL), upper(p, HUGE_VAL);
  for (size_t j = 0; j < p; j++) {
    if (pb->lower && std::isfinite(pb->lower[j])) {
      lower[j] = pb->lower[j];
      problem.SetParameterLowerBound(x, static_cast<int>(j), lower[j]);
      bounded = true;
    }
    if (pb->upper && std::isfinite(pb->upper[j])) {
      upper[j] = pb->upper[j];
      problem.SetParameterUpperBound(x, static_cast<int>(j), upper[j]);
      bounded = true;
    }
  }

  ctx.ftol = opt->ftol;
  Monitor monitor(&ctx);
  ceres::Solver::Options so;
  so.minimizer_type = ceres::TRUST_REGION;
  so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  so.linear_solver_type = opt->linear_solver == DEAP_LSQ_CHOLESKY ? ceres::DENSE_NORMAL_CHOLESKY
                                                                  : ceres::DENSE_QR;
  so.initial_trust_region_radius = kInitialTrustRegionRadius;
  so.max_num_iterations = opt->max_iterations;
  so.function_tolerance = 0.0;  // ftol is applied by the Monitor instead
  so.parameter_tolerance = opt->xtol;
  so.gradient_tolerance = opt->gtol;
  so.max_num_consecutive_invalid_steps = kMaxInvalidSteps;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  so.callbacks.push_back(&monitor);
  std::string why;
  // Solve() would LOG(ERROR) invalid options; check them first, silently.
  if (!so.IsValid(&why))
    return DEAP_FAIL(err, DEAP_EINVAL, "lsq ceres: invalid options: %s", why.c_str());

  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  int rc = RunStatus(ctx, summary, err);
  if (rc) return rc;
  s->initial_cost = summary.initial_cost;
  Accumulate(ctx, summary, s);

  // Ceres keeps bounds by projecting each step onto the box, which can stall a little way
  // off the constrained optimum when a bound is active and the parameters are correlated.
  // Polish: hold the parameters that sit on a bound fixed (SubsetManifold) and minimise over
  // the rest; repeat while the active set grows (at most p times).
  std::vector<int> held;
  std::unique_ptr<ceres::SubsetManifold> face;
  while (bounded && s->converged && s->iterations < opt->max_iterations) {
    std::vector<int> active;
    for (size_t j = 0; j < p; j++)
      if (x[j] == lower[j] || x[j] == upper[j]) active.push_back(static_cast<int>(j));
    if (active.empty() || active == held || active.size() == p) break;
    held = active;
    face = std::make_unique<ceres::SubsetManifold>(static_cast<int>(p), held);
    problem.SetManifold(x, face.get());
    so.max_num_iterations = opt->max_iterations - s->iterations;
    ctx.ftol_met = false;
    ceres::Solve(so, &problem, &summary);
    rc = RunStatus(ctx, summary, err);
    if (rc) return rc;
    Accumulate(ctx, summary, s);
  }
  if (face) problem.SetManifold(x, nullptr);
  s->n_residual_evals += ctx.fd_evals;
  if (opt->covariance) Covariance(&problem, x, p, opt->covariance, s);
  return DEAP_OK;
}

}  // namespace

extern "C" int deap__lsq_ceres_solve(const deap_lsq_problem *problem,
                                    const deap_lsq_options *options, double *x,
                                    deap_lsq_summary *summary, deap_error *err) {
  try {
    return Solve(problem, options, x, summary, err);
  } catch (const std::bad_alloc &) {
    return DEAP_FAIL(err, DEAP_ENOMEM, "lsq ceres: out of memory");
  } catch (const std::exception &e) {
    return DEAP_FAIL(err, DEAP_ESOLVER, "lsq ceres: exception: %s", e.what());
  } catch (...) {
    return DEAP_FAIL(err, DEAP_ESOLVER, "lsq ceres: unknown exception");
  }
}
