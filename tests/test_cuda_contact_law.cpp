// The contact law compiled by nvcc evaluates exactly what the CPU reference does: the
// physics headers are shared, and the device code is built without FMA contraction, so
// the results must agree bit for bit. Skips cleanly where no CUDA device is present.
#include <gtest/gtest.h>

#include <random>

#include "engine/cuda/contact_law_device.hpp"
#include "require_device.hpp"
#include "engine/physics/contact_kinematics.hpp"

using namespace engine;

TEST(CudaContactLaw, DeviceEqualsHostBitForBit) {
  TUMBLER_REQUIRE_DEVICE(cuda::device_available);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const ContactParams p = make_contact_params(2e7, 0.3, 0.3, 5e-5, 1e-5);
  std::vector<ContactKinematics> k;
  std::vector<Vec3> history;
  const double r = 0.0015, inv_i = 1.0 / (0.4 * 3.5e-5 * r * r);
  for (int c = 0; c < 4096; ++c) {
    ParticleState a{{0, 0, 0}, {0.3 * u(rng), 0.3 * u(rng), 0.3 * u(rng)},
                    {50 * u(rng), 50 * u(rng), 50 * u(rng)}, r, inv_i, 3};
    const Vec3 dir{u(rng), u(rng), u(rng)};
    ParticleState b{(2 * r * (1 - 0.01 * (u(rng) + 1))) * (1.0 / norm(dir)) * dir,
                    {0.3 * u(rng), 0.3 * u(rng), 0.3 * u(rng)},
                    {50 * u(rng), 50 * u(rng), 50 * u(rng)}, r, inv_i, 3};
    ContactKinematics kin;
    ASSERT_TRUE(pair_kinematics(a, b, kin));
    k.push_back(kin);
    history.push_back(Vec3{1e-6 * u(rng), 1e-6 * u(rng), 1e-6 * u(rng)});
  }
  std::vector<Vec3> host_history = history;
  std::vector<ContactForce> host;
  for (std::size_t c = 0; c < k.size(); ++c) host.push_back(contact_force(p, k[c], 1e-6, host_history[c]));
  const std::vector<ContactForce> dev = cuda::contact_forces_on_device(p, k, 1e-6, history);
  for (std::size_t c = 0; c < k.size(); ++c) {
    ASSERT_EQ(dev[c].force.x, host[c].force.x) << c;
    ASSERT_EQ(dev[c].force.y, host[c].force.y) << c;
    ASSERT_EQ(dev[c].force.z, host[c].force.z) << c;
    ASSERT_EQ(dev[c].torque.x, host[c].torque.x) << c;
    ASSERT_EQ(dev[c].torque.y, host[c].torque.y) << c;
    ASSERT_EQ(dev[c].torque.z, host[c].torque.z) << c;
    ASSERT_EQ(history[c].x, host_history[c].x) << c;
    ASSERT_EQ(history[c].y, host_history[c].y) << c;
    ASSERT_EQ(history[c].z, host_history[c].z) << c;
  }
}
