// Peer driver of benchmarks/vs_autogenu.py: one closed-loop run of one of AutoGenU's
// generated C++ examples (ohtsukalab/autogenu-jupyter, MIT), with the settings of
// that example's main.cpp, every update timed, and one JSON line at the end in the
// peer protocol of vs_autogenu.py:
//
//   {"update_ms": [...], "final_residual": ..., "max_bound_violation": ...,
//    "final_state": [...], "solver": "..."}
//
// vs_autogenu.py compiles this file once per row (--autogenu DIR), with the
// example's folder on the include path (for its ocp.hpp) and the row's settings as
// macros:
//
//   PEER_OCP            the example's OCP class, e.g. cgmres::OCP_cartpole
//   PEER_MULTIPLE       1: MultipleShootingCGMRESSolver, 0: SingleShootingCGMRESSolver
//   PEER_N, PEER_KMAX   horizon stages and GMRES iterations
//   PEER_TF, PEER_ALPHA horizon length (s) and its growth rate (1/s; 0: fixed)
//   PEER_KMAX_INIT      GMRES iterations of the zero-horizon initialisation
//   PEER_INIT_MAX_ITER  its Newton iterations at most (0: start from the guess)
//   PEER_UC0            the initial guess of [u, constraint multipliers], comma-separated
//   PEER_RK_GILL        optional, 1: the plant of AutoGenU's notebook instead, the update
//                       at (t, x) first, then one Runge-Kutta-Gill step with its input
//   PEER_TRACE          optional: print, for the first PEER_TRACE updates, one line
//                       "trace k t [x] [u_0 v_0 mu_0 ... of every stage]" on stderr
//                       (the solution after the initialisation as k = -1), full
//                       precision, for step-by-step comparisons
//
// The loop is main.cpp's: explicit Euler on the OCP's own state equation with the
// first input of the previous update, then the update at (t, x); only the update is
// timed (std::chrono::steady_clock).

#include "ocp.hpp"

#include "cgmres/multiple_shooting_cgmres_solver.hpp"
#include "cgmres/single_shooting_cgmres_solver.hpp"
#include "cgmres/zero_horizon_ocp_solver.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#ifndef PEER_TRACE
#define PEER_TRACE 0
#endif
#ifndef PEER_RK_GILL
#define PEER_RK_GILL 0
#endif

namespace {

// One step of Gill's fourth-order Runge-Kutta method for x' = f(t, x, u), u held
// (the plant of AutoGenU's notebook; benchmarks/cartpole_notebook.py has the same).
template <class Problem, class Input>
cgmres::VectorX rk_gill_step(const Problem& ocp, double t, const cgmres::VectorX& x,
                             const Input& u, double h) {
  const double r = 1.0 / std::sqrt(2.0);
  const auto f = [&](double s, const cgmres::VectorX& y) {
    cgmres::VectorX out = cgmres::VectorX::Zero(y.size());
    ocp.eval_f(s, y, u, out);
    return cgmres::VectorX(h * out);
  };
  const cgmres::VectorX k1 = f(t, x);
  const cgmres::VectorX k2 = f(t + h / 2, x + k1 / 2);
  const cgmres::VectorX k3 = f(t + h / 2, x + (-0.5 + r) * k1 + (1 - r) * k2);
  const cgmres::VectorX k4 = f(t + h, x - r * k2 + (1 + r) * k3);
  return x + k1 / 6 + (1 - r) * k2 / 3 + (1 + r) * k3 / 3 + k4 / 6;
}

template <class Solver>
void trace(const Solver& mpc, int k, double t, const cgmres::VectorX& x) {
  std::fprintf(stderr, "trace %d %.17g", k, t);
  for (int i = 0; i < x.size(); ++i) std::fprintf(stderr, " %.17g", x[i]);
  const auto& uc = mpc.ucopt();
  for (std::size_t i = 0; i < uc.size(); ++i) {
    for (int j = 0; j < uc[i].size(); ++j) std::fprintf(stderr, " %.17g", uc[i][j]);
    if constexpr (Solver::nub > 0) {
      for (int j = 0; j < Solver::nub; ++j) std::fprintf(stderr, " %.17g", mpc.dummyopt()[i][j]);
      for (int j = 0; j < Solver::nub; ++j) std::fprintf(stderr, " %.17g", mpc.muopt()[i][j]);
    }
  }
  std::fprintf(stderr, "\n");
}

constexpr double kSamplingTime = 0.001;  // s
constexpr double kDuration = 10.0;       // s simulated

template <class Solver>
void initialise_shooting(Solver& mpc, double t0, const cgmres::VectorX& x0) {
#if PEER_MULTIPLE
  mpc.init_x_lmd(t0, x0);
#else
  (void)t0;
  (void)x0;
#endif
  mpc.init_dummy_mu();
}

}  // namespace

int main() {
  using Problem = PEER_OCP;
  Problem ocp;
  cgmres::Horizon horizon(PEER_TF, PEER_ALPHA);

  cgmres::SolverSettings settings;
  settings.sampling_time = kSamplingTime;
  settings.zeta = 1000;
  settings.finite_difference_epsilon = 1e-08;
  settings.max_iter = PEER_INIT_MAX_ITER;
  settings.opterr_tol = 1e-06;
  settings.verbose_level = 0;

  const double t0 = 0.0;
  cgmres::VectorX x0 = cgmres::VectorX::Zero(Problem::nx);

  cgmres::ZeroHorizonOCPSolver<Problem, PEER_KMAX_INIT> initializer(ocp, settings);
  cgmres::Vector<Problem::nuc> uc0;
  uc0 << PEER_UC0;
  initializer.set_uc(uc0);
  initializer.solve(t0, x0);

#if PEER_MULTIPLE
  cgmres::MultipleShootingCGMRESSolver<Problem, PEER_N, PEER_KMAX> mpc(ocp, horizon, settings);
  const char* solver_name = "MultipleShootingCGMRESSolver";
#else
  cgmres::SingleShootingCGMRESSolver<Problem, PEER_N, PEER_KMAX> mpc(ocp, horizon, settings);
  const char* solver_name = "SingleShootingCGMRESSolver";
#endif
  mpc.set_uc(initializer.ucopt());
  initialise_shooting(mpc, t0, x0);
  if (PEER_TRACE > 0) trace(mpc, -1, t0, x0);

  const int steps = static_cast<int>(std::floor(kDuration / kSamplingTime));
  std::vector<double> update_ms;
  update_ms.reserve(steps);
  double t = t0;
  double max_violation = 0.0;
  cgmres::VectorX x = x0;
  cgmres::VectorX dx = cgmres::VectorX::Zero(Problem::nx);
  for (int i = 0; i < steps; ++i) {
#if PEER_RK_GILL
    const auto start = std::chrono::steady_clock::now();
    mpc.update(t, x);
    const auto stop = std::chrono::steady_clock::now();
#endif
    const auto u = mpc.uopt()[0];  // applied over this sampling period
    for (int j = 0; j < Problem::nub; ++j) {
      const int k = Problem::ubound_indices[j];
      max_violation = std::max({max_violation, ocp.umin[j] - u[k], u[k] - ocp.umax[j]});
    }
#if PEER_RK_GILL
    const cgmres::VectorX x1 = rk_gill_step(ocp, t, x, u, kSamplingTime);
#else
    dx.setZero();
    ocp.eval_f(t, x, u, dx);
    const cgmres::VectorX x1 = x + kSamplingTime * dx;
    const auto start = std::chrono::steady_clock::now();
    mpc.update(t, x);
    const auto stop = std::chrono::steady_clock::now();
#endif
    update_ms.push_back(std::chrono::duration<double, std::milli>(stop - start).count());
    if (i < PEER_TRACE) trace(mpc, i, t, x);
    x = x1;
    t += kSamplingTime;
  }

  std::printf("{\"update_ms\": [");
  for (std::size_t i = 0; i < update_ms.size(); ++i) {
    std::printf(i ? ", %.6g" : "%.6g", update_ms[i]);
  }
  std::printf("], \"final_residual\": %.17g, \"max_bound_violation\": %.17g, \"final_state\": [",
              static_cast<double>(mpc.optError()), max_violation);
  for (int i = 0; i < Problem::nx; ++i) {
    std::printf(i ? ", %.17g" : "%.17g", static_cast<double>(x[i]));
  }
  std::printf("], \"solver\": \"AutoGenU %s N=%d kmax=%d\"}\n", solver_name, PEER_N, PEER_KMAX);
  return 0;
}
