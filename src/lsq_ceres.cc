// The "ceres" least-squares backend: a thin extern "C" shim around Ceres Solver. All residuals
// live in one residual block over one parameter block, which keeps Ceres' per-block
// bookkeeping (the per-solve overhead that matters for the 3-parameter, 1e3..1e5 residual
// fits) to a single block. Nothing is printed; every exception is caught at this boundary.
#include "deapfit/lsq.h"
#include "internal.h"
#include "lsq_backend.h"

#include <ceres/ceres.h>
#include <ceres/covariance.h>

#include <cmath>
#include <cstring>
#include <exception>
#include <string>
#include <utility>
#include <vector>

namespace {

// Shared by the cost function and the abort callback of one solve.
struct CeresContext {
  const deap_lsq_problem *problem;
  deap_jacobian_kind jacobian;
  std::vector<double> fd_work;  // finite-difference scratch
  int fd_evals = 0;
  int callback_rc = 0;              // first nonzero value a user callback returned
  const char *callback = nullptr;   // which callback
};

bool AllFinite(const double *v, size_t n) {
  double acc = 0.0;  // 0*v is NaN exactly when v is inf or NaN
  for (size_t i = 0; i < n; i++) acc += 0.0 * v[i];
  return acc == 0.0;
}

class CallbackCost final : public ceres::CostFunction {
 public:
  explicit CallbackCost(CeresContext *ctx) : ctx_(ctx) {
    set_num_residuals(static_cast<int>(ctx->problem->n_residuals));
    mutable_parameter_block_sizes()->push_back(static_cast<int32_t>(ctx->problem->n_params));
  }

  // Returning false makes Ceres reject a trial step (or fail at the initial point) without
  // logging; Ceres' own validity check would LOG(WARNING) on non-finite values, so they are
  // caught here first.
  bool Evaluate(double const *const *parameters, double *residuals,
                double **jacobians) const override {
    const deap_lsq_problem *pb = ctx_->problem;
    const double *x = parameters[0];
    const size_t n = pb->n_residuals, p = pb->n_params;
    double *J = jacobians ? jacobians[0] : nullptr;
    int rc;
    if (J && ctx_->jacobian == DEAP_JAC_ANALYTIC) {
      rc = pb->jacobian(x, residuals, J, pb->user_data);
      if (rc) return Fail(rc, "jacobian");
    } else {
      rc = pb->residual(x, residuals, pb->user_data);
      if (rc) return Fail(rc, "residual");
      if (J) {
        rc = deap_lsq_numeric_jacobian(pb, ctx_->jacobian, x, residuals, J,
                                       ctx_->fd_work.data(), &ctx_->fd_evals);
        if (rc) return Fail(rc, "residual");
      }
    }
    if (!AllFinite(residuals, n)) return false;
    if (J && !AllFinite(J, n * p)) return false;
    return true;
  }

 private:
  bool Fail(int rc, const char *which) const {
    if (!ctx_->callback_rc) {
      ctx_->callback_rc = rc;
      ctx_->callback = which;
    }
    return false;
  }
  CeresContext *ctx_;
};

// Turns a failed user callback into an immediate stop instead of a rejected step.
class AbortOnCallbackFailure final : public ceres::IterationCallback {
 public:
  explicit AbortOnCallbackFailure(const CeresContext *ctx) : ctx_(ctx) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary &) override {
    return ctx_->callback_rc ? ceres::SOLVER_ABORT : ceres::SOLVER_CONTINUE;
  }

 private:
  const CeresContext *ctx_;
};

void Covariance(ceres::Problem *problem, double *x, size_t p, deap_lsq_summary *s) {
  ceres::Covariance::Options copt;
  copt.algorithm_type = ceres::DENSE_SVD;
  copt.min_reciprocal_condition_number = DEAP_LSQ_COV_MIN_RCOND_JTJ;
  copt.null_space_rank = 0;  // rank deficient: Compute() fails, reported as covariance_ok = 0
  copt.num_threads = 1;
  copt.apply_loss_function = false;
  ceres::Covariance covariance(copt);
  std::vector<std::pair<const double *, const double *>> blocks{{x, x}};
  if (!covariance.Compute(blocks, problem)) return;
  if (!covariance.GetCovarianceBlock(x, x, s->covariance)) return;
  for (size_t j = 0; j < p; j++)
    if (!(s->covariance[j * p + j] > 0.0)) return;
  s->covariance_ok = 1;
}

int Solve(const deap_lsq_problem *pb, const deap_lsq_options *opt, double *x,
          deap_lsq_summary *s, deap_error *err) {
  const size_t p = pb->n_params;
  CeresContext ctx;
  ctx.problem = pb;
  ctx.jacobian = opt->jacobian;
  if (opt->jacobian != DEAP_JAC_ANALYTIC) ctx.fd_work.resize(deap_lsq_numeric_work_size(pb));

  // The cost function lives on this stack frame; the problem must not delete it.
  CallbackCost cost(&ctx);
  ceres::Problem::Options popt;
  popt.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  popt.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(popt);
  problem.AddResidualBlock(&cost, nullptr, x);
  for (size_t j = 0; j < p; j++) {
    if (pb->lower && std::isfinite(pb->lower[j]))
      problem.SetParameterLowerBound(x, static_cast<int>(j), pb->lower[j]);
    if (pb->upper && std::isfinite(pb->upper[j]))
      problem.SetParameterUpperBound(x, static_cast<int>(j), pb->upper[j]);
  }

  AbortOnCallbackFailure abort_callback(&ctx);
  ceres::Solver::Options so;
  so.minimizer_type = ceres::TRUST_REGION;
  so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = opt->max_iterations;
  so.function_tolerance = opt->ftol;
  so.parameter_tolerance = opt->xtol;
  so.gradient_tolerance = opt->gtol;
  // A non-finite trial point is a rejected step (as in GSL), not a failure: allow the trust
  // region to shrink by 2^30 before giving up.
  so.max_num_consecutive_invalid_steps = 30;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  so.callbacks.push_back(&abort_callback);
  std::string why;
  // Solve() would LOG(ERROR) invalid options; check them first, silently.
  if (!so.IsValid(&why))
    return DEAP_FAIL(err, DEAP_EINVAL, "lsq ceres: invalid options: %s", why.c_str());

  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);

  if (ctx.callback_rc)
    return DEAP_FAIL(err, DEAP_ESOLVER, "lsq ceres: %s callback returned %d", ctx.callback,
                     ctx.callback_rc);
  if (summary.termination_type == ceres::FAILURE ||
      summary.termination_type == ceres::USER_FAILURE) {
    if (!(summary.initial_cost >= 0.0) || summary.iterations.size() <= 1)
      return DEAP_FAIL(err, DEAP_ESOLVER,
                       "lsq ceres: residuals or Jacobian not finite at the initial point (%s)",
                       summary.message.c_str());
    return DEAP_FAIL(err, DEAP_ESOLVER, "lsq ceres: %s", summary.message.c_str());
  }
  s->iterations = summary.num_successful_steps + summary.num_unsuccessful_steps;
  s->n_residual_evals = summary.num_residual_evaluations + ctx.fd_evals;
  s->n_jacobian_evals = summary.num_jacobian_evaluations;
  s->initial_cost = summary.initial_cost;  // Ceres' cost is already 1/2 |r|^2
  s->final_cost = summary.final_cost;
  s->converged = summary.termination_type == ceres::CONVERGENCE ||
                 summary.termination_type == ceres::USER_SUCCESS;
  deap_strlcpy(s->termination, summary.message.c_str(), sizeof s->termination);
  if (opt->compute_covariance) Covariance(&problem, x, p, s);
  return DEAP_OK;
}

}  // namespace

extern "C" int deap_lsq_ceres_solve(const deap_lsq_problem *problem,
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
