// Pinocchio's own per-call timing of the FR3 model terms, for tools/perf/run.sh: the model that
// tools/perf/model_pinocchio.py builds from robot/fr3.urdf (exported as `pin_model.txt`: the
// wheel of `pin` ships no urdfdom headers, so the model is rebuilt here joint by joint), the
// terms at the exported joint states written for the check, then each term timed call by call.
//
//   model_pinocchio DIR CALLS
//
// DIR/pin_model.txt (written by `model_pinocchio.py export`): a line "gravity gx gy gz", then
// per joint "joint parent R00 R01 R02 R10 .. R22 px py pz mass cx cy cz Ixx Ixy Iyy Ixz Iyz Izz"
// (the joint's placement in its parent joint's frame, an RZ joint, and its body's inertia with
// the payload merged), then "frame parent R.. p.." (link8 in joint 7), then "states N" and N lines
// of q (7) and dq (7). Writes DIR/pin_cpp_terms.bin: per state, little-endian f64, pose (16,
// row-major), jacobian (42, row-major, LOCAL_WORLD_ALIGNED), mass (49, crba's upper triangle
// mirrored), coriolis (7, nonLinearEffects - computeGeneralizedGravity), gravity (7). Prints
// one JSON object: per term the median of CALLS calls (each timed alone with steady_clock, the
// states cycled, a tenth as warm-up), and `coriolis_nle_g0`: nonLinearEffects on the same
// model with zero gravity (C(q, dq) dq in one pass).
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

namespace pin = pinocchio;

static pin::SE3 read_se3(std::istream& in) {
  Eigen::Matrix3d r;
  Eigen::Vector3d p;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) in >> r(i, j);
  in >> p(0) >> p(1) >> p(2);
  return pin::SE3(r, p);
}

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: model_pinocchio DIR CALLS\n");
    return 2;
  }
  const std::string dir = argv[1];
  const long calls = std::stol(argv[2]);
  std::ifstream in(dir + "/pin_model.txt");
  if (!in) {
    std::fprintf(stderr, "error: %s/pin_model.txt is missing (model_pinocchio.py export)\n", dir.c_str());
    return 1;
  }
  pin::Model model;
  pin::FrameIndex fid = 0;
  std::vector<std::pair<Eigen::VectorXd, Eigen::VectorXd>> states;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream s(line);
    std::string key;
    s >> key;
    if (key == "gravity") {
      s >> model.gravity.linear()(0) >> model.gravity.linear()(1) >> model.gravity.linear()(2);
    } else if (key == "joint") {
      int parent;
      s >> parent;
      const pin::SE3 placement = read_se3(s);
      double mass;
      Eigen::Vector3d com;
      Eigen::Matrix<double, 6, 1> inertia;
      s >> mass >> com(0) >> com(1) >> com(2);
      for (int k = 0; k < 6; ++k) s >> inertia(k);
      const std::string name = "joint" + std::to_string(model.njoints);
      const auto j = model.addJoint(parent, pin::JointModelRZ(), placement, name);
      model.appendBodyToJoint(j, pin::Inertia(mass, com, pin::Symmetric3(inertia)), pin::SE3::Identity());
    } else if (key == "frame") {
      int parent;
      s >> parent;
      const pin::SE3 placement = read_se3(s);
      fid = model.addFrame(pin::Frame("link8", parent, placement, pin::BODY));
    } else if (key == "states") {
      long n;
      s >> n;
      for (long k = 0; k < n && std::getline(in, line); ++k) {
        std::istringstream t(line);
        Eigen::VectorXd q(7), dq(7);
        for (int i = 0; i < 7; ++i) t >> q(i);
        for (int i = 0; i < 7; ++i) t >> dq(i);
        states.emplace_back(q, dq);
      }
    }
  }
  if (model.nq != 7 || fid == 0 || states.empty()) {
    std::fprintf(stderr, "error: %s/pin_model.txt does not describe 7 joints, link8 and states\n", dir.c_str());
    return 1;
  }
  pin::Data data(model);
  pin::Model model_g0 = model;
  model_g0.gravity.setZero();
  pin::Data data_g0(model_g0);

  std::ofstream out(dir + "/pin_cpp_terms.bin", std::ios::binary);
  auto put = [&](double v) { out.write(reinterpret_cast<const char*>(&v), sizeof v); };
  for (const auto& [q, dq] : states) {
    pin::framesForwardKinematics(model, data, q);
    const Eigen::Matrix4d pose = data.oMf[fid].toHomogeneousMatrix();
    pin::Data::Matrix6x jac(6, 7);
    jac.setZero();
    pin::computeFrameJacobian(model, data, q, fid, pin::LOCAL_WORLD_ALIGNED, jac);
    pin::crba(model, data, q);
    Eigen::MatrixXd m = data.M;
    m.triangularView<Eigen::StrictlyLower>() = m.transpose().triangularView<Eigen::StrictlyLower>();
    const Eigen::VectorXd g = pin::computeGeneralizedGravity(model, data, q);
    const Eigen::VectorXd c = pin::nonLinearEffects(model, data, q, dq) - g;
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) put(pose(i, j));
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 7; ++j) put(jac(i, j));
    for (int i = 0; i < 7; ++i)
      for (int j = 0; j < 7; ++j) put(m(i, j));
    for (int i = 0; i < 7; ++i) put(c(i));
    for (int i = 0; i < 7; ++i) put(g(i));
  }
  out.close();

  pin::Data::Matrix6x jac(6, 7);
  double sink = 0;
  auto time = [&](const std::function<double(const Eigen::VectorXd&, const Eigen::VectorXd&)>& f) {
    const long warm = std::max(1L, calls / 10);
    std::vector<long> samples;
    samples.reserve(calls);
    for (long i = 0; i < warm + calls; ++i) {
      const auto& [q, dq] = states[i % states.size()];
      const auto t0 = std::chrono::steady_clock::now();
      sink += f(q, dq);
      const auto t1 = std::chrono::steady_clock::now();
      if (i >= warm) samples.push_back(std::chrono::duration_cast<std::chrono::nanoseconds>(t1 - t0).count());
    }
    std::sort(samples.begin(), samples.end());
    return samples[samples.size() / 2];
  };
  const long pose = time([&](const auto& q, const auto&) {
    pin::forwardKinematics(model, data, q);
    return pin::updateFramePlacement(model, data, fid).translation()(0);
  });
  const long jacobian = time([&](const auto& q, const auto&) {
    pin::computeFrameJacobian(model, data, q, fid, pin::LOCAL_WORLD_ALIGNED, jac);
    return jac(0, 0);
  });
  const long mass = time([&](const auto& q, const auto&) { return pin::crba(model, data, q)(0, 0); });
  const long coriolis = time([&](const auto& q, const auto& dq) {
    pin::nonLinearEffects(model, data, q, dq);
    return (data.nle - pin::computeGeneralizedGravity(model, data, q))(0);
  });
  const long coriolis_g0 =
      time([&](const auto& q, const auto& dq) { return pin::nonLinearEffects(model_g0, data_g0, q, dq)(0); });
  const long gravity = time([&](const auto& q, const auto&) { return pin::computeGeneralizedGravity(model, data, q)(0); });
  std::printf(
      "{\"pose\": {\"median_ns\": %ld}, \"jacobian\": {\"median_ns\": %ld}, \"mass\": {\"median_ns\": %ld}, "
      "\"coriolis\": {\"median_ns\": %ld}, \"coriolis_nle_g0\": {\"median_ns\": %ld}, \"gravity\": {\"median_ns\": %ld}, "
      "\"calls\": %ld, \"sink\": %g}\n",
      pose, jacobian, mass, coriolis, coriolis_g0, gravity, calls, sink);
  return 0;
}
