// C++17/Eigen reference of contactus_core::law::impedance (core/src/law.rs, method.md §5,
// C1-C8 and the null-space posture term), written the way one would write it in Eigen:
// fixed-size types, the expressions of the module docs, Eigen's LLT for (J J^T)^-1.
//
//   law <cases.bin> [calls]
//
// reads the cases written by `contactus bench --law-cases FILE` (format in README.md),
// checks that its outputs agree with the Rust law's on every case (1e-9 absolute, both with
// and without the null-space term), then times `calls` evaluations of each variant the way
// `contactus bench` does (each call on its own with the monotonic clock, a fresh case copied
// into place outside the timed region, medians and tails by nearest rank) and prints one
// JSON object: {"check": {...}, "law": {...}, "law_c1_c8": {...}, "clock_ns": _}.
#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Geometry>  // cross

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

using Vec3 = Eigen::Vector3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Vec7 = Eigen::Matrix<double, 7, 1>;
using Mat3 = Eigen::Matrix3d;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using Jac = Eigen::Matrix<double, 6, 7>;  // column-major like nalgebra

struct Gains {
  Vec6 k, d;
  double k_null, d_null;
  Vec7 q_null;
};

struct Input {
  Vec3 o_p_e;
  Mat3 o_r_e;
  Vec3 o_p_c, o_v_theta;
  Jac j_e;
  Vec7 q, dq, coriolis;
  Vec3 o_p_d;
  Mat3 o_r_d;
  Vec6 o_twist_d, o_f_e;
};

struct Output {
  Vec7 tau;
  Vec3 x_p, x_r;
  Vec6 f_cmd;
  Vec7 tau_null;
};

static Mat3 skew(const Vec3& v) {
  Mat3 m;
  m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return m;
}

// vee(log(R)), the formula of core/src/geometry.rs so3_log.
static Vec3 so3_log(const Mat3& r) {
  const Vec3 w(r(2, 1) - r(1, 2), r(0, 2) - r(2, 0), r(1, 0) - r(0, 1));
  const double s = 0.5 * w.norm();
  const double c = 0.5 * (r.trace() - 1.0);
  const double angle = std::atan2(s, c);
  if (c < 0.0 && s < 1e-3) {
    const Mat3 sym = (r + r.transpose()) * 0.5 - Mat3::Identity() * c;
    const double denom = 1.0 - c;
    int best = 0;
    for (int i = 1; i < 3; ++i)
      if (sym(i, i) > sym(best, best)) best = i;
    const Vec3 col = sym.col(best);
    const double norm = col.norm();
    if (norm <= 0.0 || denom <= 0.0) return Vec3::Zero();
    Vec3 n = col / norm;
    if (n.dot(w) < 0.0) n = -n;
    return n * angle;
  }
  if (s < 1e-8) return w * (0.5 * (1.0 + angle * angle / 6.0));
  return w * (angle / (2.0 * s));
}

// (C1)-(C8) and the null-space term; noinline like a library call.
__attribute__((noinline)) static Output impedance(const Gains& g, const Input& in) {
  Output out;
  const Vec3 r_ec = in.o_p_c - in.o_p_e;
  out.x_p = in.o_p_d - in.o_p_c;                              // C1
  out.x_r = so3_log(in.o_r_d * in.o_r_e.transpose());        // C2
  Jac j_c = in.j_e;                                           // C3
  j_c.topRows<3>() -= skew(r_ec) * in.j_e.bottomRows<3>();
  Vec6 v_task = j_c * in.dq;                                  // C4
  v_task.head<3>() += in.o_v_theta;
  const Vec6 e_v = in.o_twist_d - v_task;                     // C5
  Vec6 f_ext;                                                 // C6
  f_ext << in.o_f_e.head<3>(), in.o_f_e.tail<3>() - r_ec.cross(in.o_f_e.head<3>());
  Vec6 x;
  x << out.x_p, out.x_r;
  out.f_cmd = g.k.cwiseProduct(x) + g.d.cwiseProduct(e_v) + f_ext;  // C7
  out.tau_null.setZero();
  if (g.k_null != 0.0) {
    const Vec7 t = (g.q_null - in.q) * g.k_null - in.dq * g.d_null;
    const Eigen::LLT<Mat6> llt(in.j_e * in.j_e.transpose());
    if (llt.info() == Eigen::Success) {
      const Vec7 n = t - in.j_e.transpose() * llt.solve(in.j_e * t);
      if (n.allFinite()) out.tau_null = n;
    }
  }
  out.tau = j_c.transpose() * out.f_cmd + in.coriolis + out.tau_null;  // C8
  return out;
}

// ---- the case file ----

struct Case {
  Input in;
  Output want[2];  // [0] paper gains, [1] k_null = 0
};

static bool read_cases(const char* path, Gains& g, std::vector<Case>& cases) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return false;
  std::vector<char> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  if (bytes.size() < 16 || std::memcmp(bytes.data(), "CLAWCAS1", 8) != 0) return false;
  std::uint64_t count;
  std::memcpy(&count, bytes.data() + 8, 8);
  const std::size_t want = 16 + 8 * (21 + count * 157);
  if (bytes.size() != want) return false;
  const char* p = bytes.data() + 16;
  auto take = [&p](double* dst, int n) {
    std::memcpy(dst, p, 8 * static_cast<std::size_t>(n));
    p += 8 * n;
  };
  take(g.k.data(), 6);
  take(g.d.data(), 6);
  take(&g.k_null, 1);
  take(&g.d_null, 1);
  take(g.q_null.data(), 7);
  cases.resize(count);
  for (Case& c : cases) {
    Input& in = c.in;
    take(in.o_p_e.data(), 3);
    take(in.o_r_e.data(), 9);
    take(in.o_p_c.data(), 3);
    take(in.o_v_theta.data(), 3);
    take(in.j_e.data(), 42);
    take(in.q.data(), 7);
    take(in.dq.data(), 7);
    take(in.coriolis.data(), 7);
    take(in.o_p_d.data(), 3);
    take(in.o_r_d.data(), 9);
    take(in.o_twist_d.data(), 6);
    take(in.o_f_e.data(), 6);
    for (Output& o : c.want) {
      take(o.tau.data(), 7);
      take(o.x_p.data(), 3);
      take(o.x_r.data(), 3);
      take(o.f_cmd.data(), 6);
      take(o.tau_null.data(), 7);
    }
  }
  return true;
}

static double max_diff(const Output& a, const Output& b) {
  double m = 0.0;
  m = std::max(m, (a.tau - b.tau).cwiseAbs().maxCoeff());
  m = std::max(m, (a.x_p - b.x_p).cwiseAbs().maxCoeff());
  m = std::max(m, (a.x_r - b.x_r).cwiseAbs().maxCoeff());
  m = std::max(m, (a.f_cmd - b.f_cmd).cwiseAbs().maxCoeff());
  m = std::max(m, (a.tau_null - b.tau_null).cwiseAbs().maxCoeff());
  return m;
}

// ---- timing, as in lab/src/cmd/bench.rs ----

struct Stats {
  std::uint64_t median, p99, p999, max;
};

static Stats stats_of(std::vector<std::uint64_t>& s) {
  std::sort(s.begin(), s.end());
  auto q = [&s](double p) {
    std::size_t rank = static_cast<std::size_t>(std::ceil(p * static_cast<double>(s.size())));
    return s[rank == 0 ? 0 : rank - 1];
  };
  return {q(0.5), q(0.99), q(0.999), s.back()};
}

static std::uint64_t ns_since(std::chrono::steady_clock::time_point t0) {
  return static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - t0).count());
}

template <class T>
static inline void keep(T const& v) {
  asm volatile("" : : "r"(&v) : "memory");
}

static Stats time_law(const Gains& g, const std::vector<Case>& cases, std::size_t calls) {
  std::vector<std::uint64_t> samples(calls);
  const std::size_t warm = std::min<std::size_t>(std::max<std::size_t>(calls / 10, 1), 10000);
  Input in;
  for (std::size_t i = 0; i < warm + calls; ++i) {
    in = cases[i % cases.size()].in;  // a fresh case in place, outside the timed region
    keep(in);
    keep(g);
    const auto t0 = std::chrono::steady_clock::now();
    const Output out = impedance(g, in);
    keep(out);
    const std::uint64_t dt = ns_since(t0);
    if (i >= warm) samples[i - warm] = dt;
  }
  return stats_of(samples);
}

static std::uint64_t clock_overhead() {
  std::vector<std::uint64_t> s(10001);
  for (auto& v : s) {
    const auto t0 = std::chrono::steady_clock::now();
    v = ns_since(t0);
  }
  return stats_of(s).median;
}

static void print_stats(const char* name, const Stats& s) {
  std::printf("\"%s\": {\"median_ns\": %llu, \"p99_ns\": %llu, \"p999_ns\": %llu, \"max_ns\": %llu}", name,
              static_cast<unsigned long long>(s.median), static_cast<unsigned long long>(s.p99),
              static_cast<unsigned long long>(s.p999), static_cast<unsigned long long>(s.max));
}

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s <cases.bin> [calls]\n", argv[0]);
    return 2;
  }
  const std::size_t calls = argc > 2 ? std::strtoull(argv[2], nullptr, 10) : 1000000;
  Gains full;
  std::vector<Case> cases;
  if (!read_cases(argv[1], full, cases) || cases.empty() || calls == 0) {
    std::fprintf(stderr, "error: %s is not a law case file (contactus bench --law-cases)\n", argv[1]);
    return 2;
  }
  Gains c1_c8 = full;
  c1_c8.k_null = 0.0;
  c1_c8.d_null = 0.0;

  // The same scope: every output field of every case within 1e-9 of the Rust law's.
  double worst[2] = {0.0, 0.0};
  std::size_t dropped[2] = {0, 0};
  const Gains* gains[2] = {&full, &c1_c8};
  for (const Case& c : cases) {
    for (int v = 0; v < 2; ++v) {
      const Output got = impedance(*gains[v], c.in);
      const double d = max_diff(got, c.want[v]);
      worst[v] = std::isnan(d) ? INFINITY : std::max(worst[v], d);
      dropped[v] += (got.tau_null.isZero(0.0) != c.want[v].tau_null.isZero(0.0));
    }
  }
  const bool agree = worst[0] <= 1e-9 && worst[1] <= 1e-9 && dropped[0] == 0 && dropped[1] == 0;

  const std::uint64_t overhead = clock_overhead();
  const Stats law = time_law(full, cases, calls);
  const Stats law_c1_c8 = time_law(c1_c8, cases, calls);
  std::printf("{\"check\": {\"cases\": %zu, \"max_abs_diff_full\": %.3e, \"max_abs_diff_c1_c8\": %.3e, "
              "\"null_space_decisions_differing\": %zu, \"agree_1e-9\": %s}, ",
              cases.size(), worst[0], worst[1], dropped[0] + dropped[1], agree ? "true" : "false");
  print_stats("law", law);
  std::printf(", ");
  print_stats("law_c1_c8", law_c1_c8);
  std::printf(", \"clock_ns\": %llu}\n", static_cast<unsigned long long>(overhead));
  return agree ? 0 : 1;
}
