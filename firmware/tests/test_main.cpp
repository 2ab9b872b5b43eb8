// Runs every registered test case; exit status 1 if any check failed.
#include <cstdio>
#include <exception>

#include "harness.h"

int main() {
  int crashed = 0;
  for (const harness::Case& c : harness::registry()) {
    const int before = harness::failures();
    try {
      c.fn();
    } catch (const std::exception& e) {
      ++crashed;
      std::fprintf(stderr, "%s: exception %s\n", c.name, e.what());
    }
    std::printf("%-55s %s\n", c.name, harness::failures() == before ? "ok" : "FAIL");
  }
  const size_t n = harness::registry().size();
  std::printf("%zu tests, %d failed checks, %d exceptions\n", n, harness::failures(), crashed);
  return harness::failures() + crashed == 0 ? 0 : 1;
}
