#include <gtest/gtest.h>

#include "hemo/parallel.hpp"

using namespace hemo;

TEST(Parallel, ExplicitCountsAreHonouredAndSmallDefaultLoopsRunOnOneThread) {
  EXPECT_EQ(resolve_threads(3), 3);
  EXPECT_EQ(threads_for(3, 1), 3) << "an explicit request is the caller's choice";
  const int def = resolve_threads(0);
  ASSERT_GE(def, 1);
  EXPECT_EQ(threads_for(0, 0), 1);
  EXPECT_EQ(threads_for(0, kMinWorkPerThread - 1), 1);
  EXPECT_EQ(threads_for(0, std::size_t{1} << 40), def);
  EXPECT_LE(threads_for(0, 2 * kMinWorkPerThread), std::min(def, 2));
  const int quota = cgroup_cpu_limit();
  EXPECT_GE(quota, 0);
  if (quota > 0) {
    EXPECT_LE(def, quota) << "the default never exceeds the container's CPU quota";
  }
}
